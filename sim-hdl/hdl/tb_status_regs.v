`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for status_regs (3 lasers, 4 photodiodes, a 20 us period), clock generated here.
module tb_status_regs #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer STATUS_PERIOD_US = 20
) (
    input  wire        rst,
    input  wire        tick_us,
    input  wire [2:0]  stalled,
    input  wire [2:0]  illegal,
    input  wire        cmd_ok,
    input  wire        cmd_error,
    input  wire        status_request,
    input  wire        take,
    input  wire        dropped,
    input  wire        window_end,
    input  wire [3:0]  photo_lit,
    output wire        due,
    output wire [15:0] faults,
    output wire [7:0]  cmds_ok,
    output wire [7:0]  cmd_errors,
    output wire [7:0]  frames_dropped,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    status_regs #(.LASERS(3), .PHOTOS(4), .STATUS_PERIOD_US(STATUS_PERIOD_US)) dut (
        .clk(clk), .rst(rst), .tick_us(tick_us), .stalled(stalled), .illegal(illegal),
        .cmd_ok(cmd_ok), .cmd_error(cmd_error), .status_request(status_request), .take(take),
        .dropped(dropped), .window_end(window_end), .photo_lit(photo_lit), .due(due), .faults(faults), .cmds_ok(cmds_ok),
        .cmd_errors(cmd_errors), .frames_dropped(frames_dropped)
    );
endmodule

`default_nettype wire

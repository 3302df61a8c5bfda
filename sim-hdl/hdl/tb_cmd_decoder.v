`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for cmd_decoder: slip_rx's strobes driven by the bench, clock generated here.
module tb_cmd_decoder #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire        rst,
    input  wire [7:0]  in_data,
    input  wire        in_data_valid,
    input  wire        in_frame_end,
    input  wire        in_bad_escape,
    input  wire        in_aborted,
    output wire [7:0]  mode,
    output wire [2:0]  laser_mask,
    output wire [7:0]  glitch_width,
    output wire [23:0] timeout_us,
    output wire [95:0] win_lo,
    output wire [95:0] win_hi,
    output wire        status_request,
    output wire        cmd_ok,
    output wire        cmd_error,
    output wire [7:0]  last_seq,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    cmd_decoder #(.LASERS(3), .COUNTER_WIDTH(32), .AGE_W(24)) dut (
        .clk(clk), .rst(rst), .in_data(in_data), .in_data_valid(in_data_valid),
        .in_frame_end(in_frame_end), .in_bad_escape(in_bad_escape), .in_aborted(in_aborted),
        .mode(mode), .laser_mask(laser_mask), .glitch_width(glitch_width),
        .timeout_us(timeout_us), .win_lo(win_lo), .win_hi(win_hi),
        .status_request(status_request), .cmd_ok(cmd_ok), .cmd_error(cmd_error),
        .last_seq(last_seq)
    );
endmodule

`default_nettype wire

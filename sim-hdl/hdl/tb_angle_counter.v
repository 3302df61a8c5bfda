`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for angle_counter, clock generated here.
module tb_angle_counter #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer AGE_W = 24
) (
    input  wire                     rst,
    input  wire                     step,
    input  wire                     up,
    input  wire                     beam_rise,
    input  wire                     tick_us,
    input  wire [AGE_W-1:0]         timeout_us,
    output wire [COUNTER_WIDTH-1:0] count,
    output wire [COUNTER_WIDTH-1:0] rev_count,
    output wire                     zeroed,
    output wire                     rev_valid,
    output wire                     stalled,
    output reg                      clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    angle_counter #(.COUNTER_WIDTH(COUNTER_WIDTH), .AGE_W(AGE_W)) dut (
        .clk(clk), .rst(rst), .step(step), .up(up), .beam_rise(beam_rise), .tick_us(tick_us),
        .timeout_us(timeout_us), .count(count), .rev_count(rev_count), .zeroed(zeroed),
        .rev_valid(rev_valid), .stalled(stalled)
    );
endmodule

`default_nettype wire

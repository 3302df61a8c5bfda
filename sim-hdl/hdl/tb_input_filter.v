`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for input_filter: 4 inputs, clock generated here.
module tb_input_filter #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire       rst,
    input  wire [3:0] min_width,
    input  wire [3:0] in_async,
    output wire [3:0] level,
    output wire [3:0] rise,
    output wire [3:0] fall,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    input_filter #(.WIDTH(4), .FILTER_W(4)) dut (
        .clk(clk), .rst(rst), .min_width(min_width), .in_async(in_async),
        .level(level), .rise(rise), .fall(fall)
    );
endmodule

`default_nettype wire

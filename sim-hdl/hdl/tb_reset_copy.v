`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for reset_copy, clock generated here.
module tb_reset_copy #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire rst,
    output wire rst_out,
    output reg  clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reset_copy dut (.clk(clk), .rst(rst), .rst_out(rst_out));
endmodule

`default_nettype wire

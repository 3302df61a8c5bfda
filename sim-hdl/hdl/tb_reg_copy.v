`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for reg_copy, clock generated here.
module tb_reg_copy #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire d,
    output wire q,
    output reg  clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reg_copy dut (.clk(clk), .d(d), .q(q));
endmodule

`default_nettype wire

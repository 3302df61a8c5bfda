`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for slip_tx with a random-stall output side, clock generated here.
module tb_slip_tx #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire       rst,
    input  wire [7:0] in_data,
    input  wire       in_valid,
    input  wire       in_last,
    output wire       in_ready,
    output wire [7:0] out_data,
    output wire       out_valid,
    input  wire       out_ready,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    slip_tx dut (
        .clk(clk), .rst(rst), .in_data(in_data), .in_valid(in_valid), .in_last(in_last),
        .in_ready(in_ready), .out_data(out_data), .out_valid(out_valid), .out_ready(out_ready)
    );
endmodule

`default_nettype wire

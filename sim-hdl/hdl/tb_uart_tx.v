`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for uart_tx: the clock is generated here (much faster than a cocotb Clock).
module tb_uart_tx #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 1_000_000
) (
    input  wire       rst,
    input  wire [7:0] in_data,
    input  wire       in_valid,
    output wire       in_ready,
    output wire       txd,
    output wire       busy,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;

    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    uart_tx #(.CLK_HZ(CLK_HZ), .BAUD(BAUD)) dut (
        .clk(clk), .rst(rst),
        .in_data(in_data), .in_valid(in_valid), .in_ready(in_ready),
        .txd(txd), .busy(busy)
    );
endmodule

`default_nettype wire

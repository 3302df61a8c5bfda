`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for uart_rx, clock generated here.
module tb_uart_rx #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 1_000_000
) (
    input  wire       rst,
    input  wire       rxd,
    output wire [7:0] data,
    output wire       valid,
    output wire       framing_error,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    uart_rx #(.CLK_HZ(CLK_HZ), .BAUD(BAUD)) dut (
        .clk(clk), .rst(rst), .rxd(rxd), .data(data), .valid(valid),
        .framing_error(framing_error)
    );
endmodule

`default_nettype wire

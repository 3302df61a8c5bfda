`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for slip_rx: bytes come in on rx_data/rx_valid, clock generated here.
module tb_slip_rx #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire       rst,
    input  wire [7:0] rx_data,
    input  wire       rx_valid,
    output wire [7:0] data,
    output wire       data_valid,
    output wire       frame_end,
    output wire       bad_escape,
    output wire       aborted,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    slip_rx dut (
        .clk(clk), .rst(rst), .rx_data(rx_data), .rx_valid(rx_valid), .data(data),
        .data_valid(data_valid), .frame_end(frame_end), .bad_escape(bad_escape),
        .aborted(aborted)
    );
endmodule

`default_nettype wire

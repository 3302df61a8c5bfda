`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for frame_queue, clock generated here.
module tb_frame_queue #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer SLOTS = 4
) (
    input  wire       rst,
    input  wire [6:0] wr_addr,
    input  wire [7:0] wr_data,
    input  wire       wr_en,
    input  wire       wr_commit,
    input  wire [6:0] wr_len,
    output wire       full,
    output wire [7:0] out_data,
    output wire       out_valid,
    output wire       out_last,
    input  wire       out_ready,
    output reg        clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    frame_queue #(.SLOTS(SLOTS)) dut (
        .clk(clk), .rst(rst), .wr_addr(wr_addr), .wr_data(wr_data), .wr_en(wr_en),
        .wr_commit(wr_commit), .wr_len(wr_len), .full(full), .out_data(out_data),
        .out_valid(out_valid), .out_last(out_last), .out_ready(out_ready)
    );
endmodule

`default_nettype wire

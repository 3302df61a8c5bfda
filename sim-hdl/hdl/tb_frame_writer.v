`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for frame_writer (3 lasers, 32-bit counters), clock generated here. The bench
// plays the photodiode chain and the queue.
module tb_frame_writer #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire        rst,
    input  wire        frame_start,
    input  wire        status_due,
    input  wire        queue_full,
    output wire        status_take,
    output wire        capture_drop,
    output wire        frame_done,
    input  wire [1:0]  laser,
    input  wire [7:0]  flags,
    input  wire [31:0] rev_count,
    input  wire [31:0] start_count,
    input  wire [3:0]  chain_in,
    output wire        chain_shift_next,
    output wire        chain_shift,
    input  wire [7:0]  mode,
    input  wire [2:0]  laser_mask,
    input  wire [15:0] faults,
    input  wire [95:0] rev_counts,
    input  wire [7:0]  cmds_ok,
    input  wire [7:0]  cmd_errors,
    input  wire [7:0]  frames_dropped,
    input  wire [7:0]  last_seq,
    output wire [6:0]  wr_addr,
    output wire [7:0]  wr_data,
    output wire        wr_en,
    output wire        wr_commit,
    output wire [6:0]  wr_len,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    frame_writer #(.LASERS(3), .COUNTER_WIDTH(32), .WIDTH_W(8), .TIME_W(12), .CLK_HZ(CLK_HZ)) dut (
        .clk(clk), .rst(rst), .frame_start(frame_start), .status_due(status_due),
        .queue_full(queue_full), .status_take(status_take), .capture_drop(capture_drop),
        .frame_done(frame_done), .laser(laser), .flags(flags), .rev_count(rev_count),
        .start_count(start_count), .chain_in(chain_in), .chain_shift_next(chain_shift_next),
        .chain_shift(chain_shift), .mode(mode), .laser_mask(laser_mask), .faults(faults),
        .rev_counts(rev_counts), .cmds_ok(cmds_ok), .cmd_errors(cmd_errors),
        .frames_dropped(frames_dropped), .last_seq(last_seq), .wr_addr(wr_addr),
        .wr_data(wr_data), .wr_en(wr_en), .wr_commit(wr_commit), .wr_len(wr_len)
    );
endmodule

`default_nettype wire

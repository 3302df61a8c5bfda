`timescale 1ns / 1ps
`default_nettype none

// One registered copy of a control signal (the reset, the read-out shift), for one block.
// ccpu_top gives each block its own copy so that no single net carries the signal across the
// chip to hundreds of flip-flops (on the iCE40 the global buffers are taken). keep_hierarchy
// stops yosys from merging the copies back into one flip-flop, which it does to identical
// registers. A copy follows d a clock later. It starts at 0: every register starts at its
// initial value anyway, and an iCE40 flip-flop that starts at 1 is stored inverted, with a LUT
// on its output.
(* keep_hierarchy *)
module reg_copy (
    input  wire clk,
    input  wire d,
    output wire q
);
    reg q_reg = 1'b0;
    always @(posedge clk) q_reg <= d;
    assign q = q_reg;
endmodule

`default_nettype wire

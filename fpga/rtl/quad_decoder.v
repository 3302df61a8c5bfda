`timescale 1ns / 1ps
`default_nettype none

// Quadrature decoder for conditioned encoder channels A and B. 4x mode counts every edge of
// both channels (5126 lines -> 20504 counts/rev); X2_XOR=1 counts rising edges of A^B, the
// thesis's XOR doubling (10252 counts/rev). A transition where both channels change in one clock
// is illegal: it is flagged and not counted. Outputs are registered (one clock after the input
// changes); ccpu_top delays the photodiode and beam-break edges by the same clock.
module quad_decoder #(
    parameter integer X2_XOR = 0
) (
    input  wire clk,
    input  wire rst,
    input  wire a,
    input  wire b,
    output wire step,     // one count this clock
    output wire up,       // direction of that count: 1 when A leads B
    output wire illegal   // both channels changed in one clock
);

    reg a_reg = 1'b0;
    reg b_reg = 1'b0;
    reg step_reg = 1'b0;
    // The direction is kept inverted: the angle counter's adders add ~up to every bit above the
    // lowest, and so take this register itself. It starts at 0 (up), as iCE40 flip-flops do (an
    // initial 1 is made with inverters); up means nothing before the first step anyway.
    reg dn_reg = 1'b0;
    reg illegal_reg = 1'b0;

    wire a_changed = a ^ a_reg;
    wire b_changed = b ^ b_reg;
    wire single = a_changed ^ b_changed;
    wire xor_rise = (a ^ b) & ~(a_reg ^ b_reg);

    assign step = step_reg;
    assign up = ~dn_reg;
    assign illegal = illegal_reg;

    always @(posedge clk) begin
        a_reg <= a;
        b_reg <= b;
        step_reg <= ~rst & (X2_XOR != 0 ? xor_rise & single : single);
        dn_reg <= ~(a ^ b_reg);
        illegal_reg <= a_changed & b_changed & ~rst;
    end

endmodule

`default_nettype wire

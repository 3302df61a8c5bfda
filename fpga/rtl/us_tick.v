`timescale 1ns / 1ps
`default_nettype none

// The microsecond time base: a one-clock tick every CLK_HZ / 1e6 clocks (the motor timeouts
// and the STATUS period count it). The divider's last clock is registered a clock ahead, so the
// tick and the divider's clear start at a register.
module us_tick #(
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire clk,
    input  wire rst,
    output wire tick
);

    localparam integer US_DIV = CLK_HZ / 1_000_000;

    reg [7:0] div_reg = 8'd0;
    reg       last_reg = 1'b0;  // the divider's last clock: known a clock ahead
    reg       tick_reg = 1'b0;
    always @(posedge clk) begin
        tick_reg <= 1'b0;
        last_reg <= !rst && (div_reg == US_DIV[7:0] - 8'd2);
        if (rst || last_reg) begin
            div_reg <= 8'd0;
            tick_reg <= ~rst;
        end else begin
            div_reg <= div_reg + 8'd1;
        end
    end
    assign tick = tick_reg;

endmodule

`default_nettype wire

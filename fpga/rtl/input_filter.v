`timescale 1ns / 1ps
`default_nettype none

// Input conditioning for asynchronous inputs: a 2-flip-flop synchroniser per bit, then a glitch
// filter that passes a new level only after it has held for min_width clocks. Every bit sees the
// same latency (2 + max(min_width, 1) clocks), so relative edge timing is preserved.
module input_filter #(
    parameter integer WIDTH = 1,
    parameter integer FILTER_W = 8
) (
    input  wire                clk,
    input  wire                rst,
    input  wire [FILTER_W-1:0] min_width,  // clocks a new level must hold; 0 and 1 both mean 1

    input  wire [WIDTH-1:0]    in_async,
    output wire [WIDTH-1:0]    level,      // filtered level
    output wire [WIDTH-1:0]    rise,       // one-clock strobe when level goes high
    output wire [WIDTH-1:0]    fall        // one-clock strobe when level goes low
);

    reg [WIDTH-1:0] meta_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0] sync_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0] level_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0] rise_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0] fall_reg = {WIDTH{1'b0}};

    assign level = level_reg;
    assign rise = rise_reg;
    assign fall = fall_reg;

    always @(posedge clk) begin
        meta_reg <= in_async;
        sync_reg <= meta_reg;
    end

    genvar i;
    generate
        for (i = 0; i < WIDTH; i = i + 1) begin : bit_filter
            reg [FILTER_W-1:0] held_reg = {FILTER_W{1'b0}};  // clocks the new level has held
            wire accept = (sync_reg[i] != level_reg[i]) && (held_reg + 1'b1 >= min_width);

            always @(posedge clk) begin
                rise_reg[i] <= 1'b0;
                fall_reg[i] <= 1'b0;
                if (rst) begin
                    level_reg[i] <= 1'b0;
                    held_reg <= {FILTER_W{1'b0}};
                end else if (accept) begin
                    level_reg[i] <= sync_reg[i];
                    rise_reg[i] <= sync_reg[i];
                    fall_reg[i] <= ~sync_reg[i];
                    held_reg <= {FILTER_W{1'b0}};
                end else if (sync_reg[i] != level_reg[i]) begin
                    held_reg <= held_reg + 1'b1;
                end else begin
                    held_reg <= {FILTER_W{1'b0}};
                end
            end
        end
    endgenerate

endmodule

`default_nettype wire

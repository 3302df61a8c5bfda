`timescale 1ns / 1ps
`default_nettype none

// Input conditioning for asynchronous inputs: a 2-flip-flop synchroniser per bit, then a glitch
// filter that passes a new level only after it has held for min_width clocks (at most
// 2^FILTER_W - 1). Every bit sees the same latency (2 + max(min_width, 1) clocks), so relative
// edge timing is preserved. The filter works on the whole vector and skips the per-bit work on
// clocks where no bit is changing, which keeps event-driven simulation fast.
module input_filter #(
    parameter integer WIDTH = 1,
    parameter integer FILTER_W = 4
) (
    input  wire                clk,
    input  wire                rst,
    input  wire [FILTER_W-1:0] min_width,  // clocks a new level must hold; 0 and 1 both mean 1

    input  wire [WIDTH-1:0]    in_async,
    output wire [WIDTH-1:0]    level,      // filtered level
    output wire [WIDTH-1:0]    rise,       // one-clock strobe when level goes high
    output wire [WIDTH-1:0]    fall        // one-clock strobe when level goes low
);

    reg [WIDTH-1:0]    meta_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    sync_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    level_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    rise_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    fall_reg = {WIDTH{1'b0}};
    reg [FILTER_W-1:0] held_mem [0:WIDTH-1];  // clocks the new level has held, per bit
    // some bit may differ from its level this clock: registered, so the skip is off the
    // per-bit paths. A bit can only differ if it differed a clock ago or its synchroniser moved.
    reg                work_reg = 1'b0;
    reg [FILTER_W-1:0] limit_reg = {FILTER_W{1'b0}};  // accept when held reaches this

    wire [WIDTH-1:0] differs = sync_reg ^ level_reg;

    assign level = level_reg;
    assign rise = rise_reg;
    assign fall = fall_reg;

    integer i;
    initial begin
        for (i = 0; i < WIDTH; i = i + 1) held_mem[i] = {FILTER_W{1'b0}};
    end

    always @(posedge clk) begin
        meta_reg <= in_async;
        sync_reg <= meta_reg;
        work_reg <= (differs != 0) || (meta_reg != sync_reg);
        limit_reg <= (min_width == 0) ? {FILTER_W{1'b0}} : min_width - 1'b1;
    end

    always @(posedge clk) begin
        if (rise_reg != 0) rise_reg <= {WIDTH{1'b0}};
        if (fall_reg != 0) fall_reg <= {WIDTH{1'b0}};
        if (rst) begin
            level_reg <= {WIDTH{1'b0}};
            for (i = 0; i < WIDTH; i = i + 1) held_mem[i] <= {FILTER_W{1'b0}};
        end else if (work_reg) begin
            for (i = 0; i < WIDTH; i = i + 1) begin
                if (!differs[i]) begin
                    held_mem[i] <= {FILTER_W{1'b0}};
                end else if (held_mem[i] == limit_reg) begin
                    level_reg[i] <= sync_reg[i];
                    rise_reg[i] <= sync_reg[i];
                    fall_reg[i] <= ~sync_reg[i];
                    held_mem[i] <= {FILTER_W{1'b0}};
                end else begin
                    held_mem[i] <= held_mem[i] + 1'b1;
                end
            end
        end
    end

endmodule

`default_nettype wire

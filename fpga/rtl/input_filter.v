`timescale 1ns / 1ps
`default_nettype none

// Input conditioning for asynchronous inputs: a 2-flip-flop synchroniser per bit, then a glitch
// filter that passes a new level only after it has held for min_width clocks (at most
// 2^FILTER_W - 1). Every bit sees the same latency (2 + max(min_width, 1) clocks), so relative
// edge timing is preserved. The filter works on the whole vector and skips the per-bit work on
// clocks where no bit is changing, which keeps event-driven simulation fast.
// Its own hierarchy in synthesis: its outputs are registers, so nothing is lost at the
// boundary, and LUT mapping here is not relaxed to the depth of the rest of the design (the work
// flags became chains of four LUTs).
(* keep_hierarchy *)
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

    localparam integer GROUP = 4;  // bits per work flag
    localparam integer GROUPS = (WIDTH + GROUP - 1) / GROUP;

    reg [WIDTH-1:0]    meta_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    sync_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    level_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    rise_reg = {WIDTH{1'b0}};
    reg [WIDTH-1:0]    fall_reg = {WIDTH{1'b0}};
    reg [FILTER_W-1:0] held_mem [0:WIDTH-1];  // clocks the new level has held, per bit
    // held == limit, per bit, kept with each update of held so the accept is a LUT away from
    // registers: next = held + 1 == limit while counting, limit == 0 after a restart
    reg [WIDTH-1:0]    due_reg = {WIDTH{1'b1}};
    // per group of GROUP bits: some bit of it may differ from its level this clock, or the
    // width changed. Registered, so the skip is off the per-bit paths, and a flag per group, so
    // each is two LUT levels and each bit's enable takes one flag. A bit can only differ if it
    // differed a clock ago or its synchroniser moved.
    reg [GROUPS-1:0]   work_reg = {GROUPS{1'b1}};
    reg [FILTER_W-1:0] width_was_reg = {FILTER_W{1'b0}};  // min_width a clock ago
    reg [FILTER_W-1:0] limit_m1_reg = {FILTER_W{1'b1}};  // limit - 1 (all ones for 0: unused)
    reg                limit_zero_reg = 1'b1;
    // the width changed a clock ago (0 to 1 or back too, though both mean 1: a work clock more
    // is harmless, and comparing the widths themselves keeps the subtraction off this path)
    reg                limit_moved_reg = 1'b1;

    // sync_reg ^ level_reg, kept in a register of its own (from the synchroniser and the
    // accept, never from level_reg): the levels drive the decoders across the chip, and the
    // filter's logic would otherwise wait for them to come back
    reg  [WIDTH-1:0] differs_reg = {WIDTH{1'b0}};
    wire [WIDTH-1:0] active = differs_reg | (meta_reg ^ sync_reg);

    reg [GROUPS-1:0] group_active;
    integer g, j;
    always @(*) begin
        group_active = {GROUPS{1'b0}};
        for (g = 0; g < GROUPS; g = g + 1)
            for (j = g * GROUP; j < (g + 1) * GROUP && j < WIDTH; j = j + 1)
                group_active[g] = group_active[g] | active[j];
    end

    // each bit's group flag, and the bits whose new level is accepted this clock
    reg [WIDTH-1:0] work_bits;
    integer b;
    always @(*) begin
        for (b = 0; b < WIDTH; b = b + 1) work_bits[b] = work_reg[b / GROUP];
    end
    wire [WIDTH-1:0] accept = work_bits & differs_reg & due_reg;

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
        // a new width restarts every count (below) with its own `due`
        work_reg <= group_active | {GROUPS{limit_moved_reg || rst}};
        limit_moved_reg <= (min_width != width_was_reg);
        width_was_reg <= min_width;
        // each a function of min_width alone: a LUT per bit
        limit_m1_reg <= (min_width <= 1) ? {FILTER_W{1'b1}} : min_width - {{(FILTER_W-2){1'b0}}, 2'd2};
        limit_zero_reg <= (min_width <= 1);
    end

    always @(posedge clk) begin
        if (rst) begin
            level_reg <= {WIDTH{1'b0}};
            differs_reg <= meta_reg;  // the synchroniser's next value against level 0
            rise_reg <= {WIDTH{1'b0}};
            fall_reg <= {WIDTH{1'b0}};
            due_reg <= {WIDTH{limit_zero_reg}};
            for (i = 0; i < WIDTH; i = i + 1) held_mem[i] <= {FILTER_W{1'b0}};
        end else begin
            // an accepted bit differed, so its level flips to the synchroniser's
            level_reg <= level_reg ^ accept;
            differs_reg <= meta_reg ^ sync_reg ^ (differs_reg & ~accept);
            rise_reg <= accept & sync_reg;
            fall_reg <= accept & ~sync_reg;
            if (work_reg != 0) begin  // (skips the loop in simulation)
                for (i = 0; i < WIDTH; i = i + 1) if (work_bits[i]) begin
                    if (!differs_reg[i] || due_reg[i]) begin
                        held_mem[i] <= {FILTER_W{1'b0}};
                        due_reg[i] <= limit_zero_reg;
                    end else begin
                        held_mem[i] <= held_mem[i] + 1'b1;
                        due_reg[i] <= (held_mem[i] == limit_m1_reg);
                    end
                end
            end
        end
    end

endmodule

`default_nettype wire

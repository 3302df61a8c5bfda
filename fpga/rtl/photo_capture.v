`timescale 1ns / 1ps
`default_nettype none

// Capture for one photodiode. On the pulse's rising and falling edges it records the active
// motor's count and the clocks since that motor's last encoder step (dt); at the following step
// it records the clocks between the two steps around the edge (span), so the host can
// interpolate: angle = count + dt / span (in counts). Several pulses in one window (a reflection)
// are counted, and the widest pulse, measured in encoder steps, is kept.
module photo_capture #(
    parameter integer COUNTER_WIDTH = 32,
    parameter integer TIME_W = 16
) (
    input  wire                     clk,
    input  wire                     rst,
    input  wire                     clear,        // start of a window: forget the last one
    input  wire                     accept,       // rising edges start a pulse while high
    input  wire                     pd_rise,
    input  wire                     pd_fall,
    input  wire [COUNTER_WIDTH-1:0] count,        // active motor's angle count
    input  wire                     step,         // active motor's encoder step
    input  wire [TIME_W-1:0]        since_step,   // clocks since the active motor's last step

    output wire                     busy,         // a pulse or a span is still open
    output wire                     hit,          // at least one whole pulse was captured
    output wire [2:0]               pulses,       // whole pulses seen, saturating at 7
    output wire [COUNTER_WIDTH-1:0] rise_count,
    output wire [COUNTER_WIDTH-1:0] fall_count,
    output wire [TIME_W-1:0]        rise_dt,
    output wire [TIME_W-1:0]        rise_span,
    output wire [TIME_W-1:0]        fall_dt,
    output wire [TIME_W-1:0]        fall_span
);

    // the pulse in progress
    reg                     open_reg = 1'b0;
    reg [COUNTER_WIDTH-1:0] cur_rise_count_reg = {COUNTER_WIDTH{1'b0}};
    reg [TIME_W-1:0]        cur_rise_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        cur_rise_span_reg = {TIME_W{1'b0}};
    reg                     cur_span_wait_reg = 1'b0;
    reg [11:0]              cur_width_reg = 12'd0;  // steps, saturating

    // the widest whole pulse so far
    reg                     hit_reg = 1'b0;
    reg [2:0]               pulses_reg = 3'd0;
    reg [COUNTER_WIDTH-1:0] rise_count_reg = {COUNTER_WIDTH{1'b0}};
    reg [COUNTER_WIDTH-1:0] fall_count_reg = {COUNTER_WIDTH{1'b0}};
    reg [TIME_W-1:0]        rise_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        rise_span_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        fall_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        fall_span_reg = {TIME_W{1'b0}};
    reg                     rise_span_wait_reg = 1'b0;
    reg                     fall_span_wait_reg = 1'b0;
    reg [11:0]              width_reg = 12'd0;

    // registered a clock ahead of the fall, so the comparison is off the commit path; a step in
    // that clock can make the choice between two pulses of nearly equal width one count off
    reg widest_reg = 1'b1;
    always @(posedge clk) widest_reg <= !hit_reg || (cur_width_reg > width_reg);
    wire widest = widest_reg;
    wire closing = pd_fall && open_reg;

    assign busy = open_reg || cur_span_wait_reg || rise_span_wait_reg || fall_span_wait_reg;
    assign hit = hit_reg;
    assign pulses = pulses_reg;
    assign rise_count = rise_count_reg;
    assign fall_count = fall_count_reg;
    assign rise_dt = rise_dt_reg;
    assign rise_span = rise_span_reg;
    assign fall_dt = fall_dt_reg;
    assign fall_span = fall_span_reg;

    // the pulse in progress
    always @(posedge clk) begin
        if (rst || clear) begin
            open_reg <= 1'b0;
            cur_span_wait_reg <= 1'b0;
        end else if (pd_rise && accept) begin
            open_reg <= 1'b1;
            cur_rise_count_reg <= count;
            cur_rise_dt_reg <= since_step;
            cur_rise_span_reg <= since_step;
            cur_span_wait_reg <= ~step;
            cur_width_reg <= 12'd0;
        end else begin
            if (closing) open_reg <= 1'b0;
            if (step) begin
                if (cur_span_wait_reg) cur_rise_span_reg <= since_step;
                cur_span_wait_reg <= 1'b0;
                if (open_reg && cur_width_reg != 12'hFFF) cur_width_reg <= cur_width_reg + 12'd1;
            end
        end
    end

    // the widest whole pulse
    always @(posedge clk) begin
        if (rst || clear) begin
            hit_reg <= 1'b0;
            pulses_reg <= 3'd0;
            rise_span_wait_reg <= 1'b0;
            fall_span_wait_reg <= 1'b0;
        end else begin
            if (step) begin
                if (rise_span_wait_reg) rise_span_reg <= since_step;
                if (fall_span_wait_reg) fall_span_reg <= since_step;
                rise_span_wait_reg <= 1'b0;
                fall_span_wait_reg <= 1'b0;
            end
            if (closing) begin
                if (pulses_reg != 3'd7) pulses_reg <= pulses_reg + 3'd1;
                if (widest) begin
                    hit_reg <= 1'b1;
                    width_reg <= cur_width_reg;
                    rise_count_reg <= cur_rise_count_reg;
                    rise_dt_reg <= cur_rise_dt_reg;
                    rise_span_reg <= (step && cur_span_wait_reg) ? since_step : cur_rise_span_reg;
                    rise_span_wait_reg <= cur_span_wait_reg && !step;
                    fall_count_reg <= count;
                    fall_dt_reg <= since_step;
                    fall_span_reg <= since_step;
                    fall_span_wait_reg <= ~step;
                end
            end
        end
    end

endmodule

`default_nettype wire

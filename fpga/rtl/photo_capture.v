`timescale 1ns / 1ps
`default_nettype none

// Capture for one photodiode. On the pulse's falling edge it records the active motor's count
// and the pulse's width in encoder steps (counted while it is open), so rise count = fall count
// - width: no count is held for a pulse in progress. On both edges it records the clocks since
// that motor's last encoder step (dt); at the following step the clocks between the two steps
// around the edge (span), so the host can interpolate: edge = count + dt / span (in counts).
// The width also picks the widest of several pulses in one window (a reflection; they are
// counted). Widths saturate at 2^WIDTH_W - 1 steps (255: 4.5 deg
// at 20504 counts/rev, a 5 mm photodiode 64 mm from the laser): a pulse longer than that is
// counted but never kept, as its fall is unknown.
// The frame writer reads the result by shifting it out four bits at a time (ccpu_top chains the
// fields of all photodiodes in frame order): each field is a shift register with a nibble in
// and out, so reading costs a 2:1 multiplexer in front of each result flip-flop instead of a
// wide byte multiplexer. Fields are zero after a full read; COUNTER_WIDTH, WIDTH_W and TIME_W are
// multiples of 4.
module photo_capture #(
    parameter integer COUNTER_WIDTH = 32,
    parameter integer TIME_W = 16,
    parameter integer WIDTH_W = 8
) (
    input  wire                     clk,
    input  wire                     rst,
    input  wire                     clear,        // start of a window: forget the last one
    input  wire                     accept,       // a rising edge starts a pulse if high
                                                  // with pd_rise_next
    input  wire                     pd_rise_next, // the rising edge, a clock ahead of count
    input  wire                     pd_fall_next, // the falling edge, a clock ahead of count
    input  wire [COUNTER_WIDTH-1:0] count,        // active motor's angle count
    input  wire                     step,         // active motor's encoder step
    input  wire [TIME_W-1:0]        since_step,   // clocks since the active motor's last step

    // read-out: while shift is high every field moves one nibble towards its low end, taking
    // shift_in[4k +: 4] at the top; fields k = fall_count, width, rise_dt, rise_span, fall_dt,
    // fall_span, pulses (4 bits). Nothing else changes a result while shifting.
    // rise_count (fall_count - width) is for the benches only.
    input  wire                     shift,
    input  wire [27:0]              shift_in,
    output wire [27:0]              shift_out,

    output wire                     busy,         // a pulse or a span is still open
    output wire                     hit,          // at least one whole pulse was captured
    output wire [2:0]               pulses,       // whole pulses seen, saturating at 7
    output wire [COUNTER_WIDTH-1:0] rise_count,
    output wire [WIDTH_W-1:0]       width,
    output wire [COUNTER_WIDTH-1:0] fall_count,
    output wire [TIME_W-1:0]        rise_dt,
    output wire [TIME_W-1:0]        rise_span,
    output wire [TIME_W-1:0]        fall_dt,
    output wire [TIME_W-1:0]        fall_span
);

    // the pulse in progress
    reg                     open_reg = 1'b0;
    reg [TIME_W-1:0]        cur_rise_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        cur_rise_span_reg = {TIME_W{1'b0}};
    reg                     cur_span_wait_reg = 1'b0;
    reg [WIDTH_W-1:0]       cur_width_reg = {WIDTH_W{1'b0}};  // steps, saturating

    // the widest whole pulse so far
    reg                     hit_reg = 1'b0;
    reg [3:0]               pulses_reg = 4'd0;  // saturates at 7; bit 3 carries read-out data
    reg [COUNTER_WIDTH-1:0] fall_count_reg = {COUNTER_WIDTH{1'b0}};
    reg [TIME_W-1:0]        rise_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        rise_span_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        fall_dt_reg = {TIME_W{1'b0}};
    reg [TIME_W-1:0]        fall_span_reg = {TIME_W{1'b0}};
    reg                     rise_span_wait_reg = 1'b0;
    reg                     fall_span_wait_reg = 1'b0;
    reg [WIDTH_W-1:0]       width_reg = {WIDTH_W{1'b0}};

    // The fall of an open pulse (closing) and its commit (taking: the fall of the widest pulse
    // so far, whose width did not saturate) are decided a clock ahead, from pd_fall_next and
    // the values the registers take next, so the hundred-odd enables taking drives come
    // straight from a flip-flop. The width comparison is registered a clock before that (wider_reg),
    // so a step in the last two clocks before a fall can make the choice between two pulses of
    // nearly equal width one count off.
    // opening too is registered from the edge a clock ahead: accept comes from the sequencer,
    // across the chip, and opening drives the enables of the pulse in progress
    reg  opening_reg = 1'b0;
    wire opening = opening_reg;
    reg  closing_reg = 1'b0;
    reg  taking_reg = 1'b0;
    reg  saturated_reg = 1'b0;  // cur_width_reg is all ones: the pulse may be longer
    reg  last_step_reg = 1'b0;  // cur_width_reg is one below all ones: the next step saturates
    reg  wider_reg = 1'b0;      // the pulse in progress is wider than the widest so far
    wire open_d = (rst || clear) ? 1'b0 : opening ? 1'b1 : (closing_reg ? 1'b0 : open_reg);
    wire counting = step && open_reg && !saturated_reg && !opening;
    // cur_width > width as the borrow of width - cur_width: a carry chain, where a compare
    // mapped to LUTs took four levels
    wire [WIDTH_W:0] width_less = {1'b0, width_reg} - {1'b0, cur_width_reg};
    wire wider_d = width_less[WIDTH_W];
    wire saturated_d = opening ? 1'b0 : (counting && last_step_reg) || saturated_reg;
    wire closing_d = pd_fall_next && open_d;
    always @(posedge clk) begin
        opening_reg <= pd_rise_next && accept;
        saturated_reg <= saturated_d;
        // kept with cur_width_reg, so the wide compare is off the commit's path (WIDTH_W >= 2:
        // the opening value is 0 or 1)
        if (opening) last_step_reg <= 1'b0;
        else if (counting) last_step_reg <= (cur_width_reg == {{(WIDTH_W-2){1'b1}}, 2'b01});
        closing_reg <= closing_d;
        wider_reg <= wider_d;
        taking_reg <= closing_d && (!hit_reg || wider_reg) && !saturated_d;
    end
    wire closing = closing_reg;
    wire taking = taking_reg;

    assign busy = open_reg || cur_span_wait_reg || rise_span_wait_reg || fall_span_wait_reg;
    assign hit = hit_reg;
    assign pulses = pulses_reg[2:0];
    assign shift_out = {pulses_reg[3:0], fall_span_reg[3:0], fall_dt_reg[3:0], rise_span_reg[3:0],
                        rise_dt_reg[3:0], width_reg[3:0], fall_count_reg[3:0]};
    assign rise_count = fall_count_reg - {{(COUNTER_WIDTH-WIDTH_W){1'b0}}, width_reg};
    assign width = width_reg;
    assign fall_count = fall_count_reg;
    assign rise_dt = rise_dt_reg;
    assign rise_span = rise_span_reg;
    assign fall_dt = fall_dt_reg;
    assign fall_span = fall_span_reg;

    // The control state (open, waits, hit, pulses) obeys rst and clear; the data registers do
    // not, so their enables are a single LUT away from registers (a clear only matters through
    // open_reg and hit_reg: data loaded in a clear's clock is never used).

    // the pulse in progress: control
    always @(posedge clk) begin
        open_reg <= open_d;
        if (rst || clear) cur_span_wait_reg <= 1'b0;
        else if (opening) cur_span_wait_reg <= ~step;
        else if (step) cur_span_wait_reg <= 1'b0;
    end

    // the pulse in progress: data
    always @(posedge clk) begin
        if (opening) begin
            cur_rise_dt_reg <= since_step;
            cur_rise_span_reg <= since_step;
            // a step in the opening clock comes after the rise (whose count is this clock's)
            cur_width_reg <= {{(WIDTH_W-1){1'b0}}, step};
        end else if (step) begin
            if (cur_span_wait_reg) cur_rise_span_reg <= since_step;
            if (counting) cur_width_reg <= cur_width_reg + 1'b1;
        end
    end

    // the widest whole pulse: control
    always @(posedge clk) begin
        if (rst || clear) begin
            hit_reg <= 1'b0;
            pulses_reg <= 4'd0;
            rise_span_wait_reg <= 1'b0;
            fall_span_wait_reg <= 1'b0;
        end else if (shift) begin
            pulses_reg <= shift_in[27:24];
            // the spans being read are final: a later step must not write into the shifted data
            rise_span_wait_reg <= 1'b0;
            fall_span_wait_reg <= 1'b0;
        end else begin
            if (step) begin
                rise_span_wait_reg <= 1'b0;
                fall_span_wait_reg <= 1'b0;
            end
            if (closing && pulses_reg != 4'd7) pulses_reg <= pulses_reg + 4'd1;
            if (taking) begin
                hit_reg <= 1'b1;
                rise_span_wait_reg <= cur_span_wait_reg && !step;
                fall_span_wait_reg <= ~step;
            end
        end
    end

    // the widest whole pulse: data, shifted out by the frame writer
    always @(posedge clk) begin
        if (shift) begin
            fall_count_reg <= {shift_in[3:0], fall_count_reg[COUNTER_WIDTH-1:4]};
            width_reg <= {shift_in[7:4], width_reg[WIDTH_W-1:4]};
            rise_dt_reg <= {shift_in[11:8], rise_dt_reg[TIME_W-1:4]};
            rise_span_reg <= {shift_in[15:12], rise_span_reg[TIME_W-1:4]};
            fall_dt_reg <= {shift_in[19:16], fall_dt_reg[TIME_W-1:4]};
            fall_span_reg <= {shift_in[23:20], fall_span_reg[TIME_W-1:4]};
        end else if (taking) begin
            width_reg <= cur_width_reg;
            fall_count_reg <= count;
            rise_dt_reg <= cur_rise_dt_reg;
            // a rise span still open is since_step if the step is now, else the wait below
            // writes it at the step: either way the choice does not depend on `step`
            rise_span_reg <= cur_span_wait_reg ? since_step : cur_rise_span_reg;
            fall_dt_reg <= since_step;
            fall_span_reg <= since_step;
        end else if (step) begin
            if (rise_span_wait_reg) rise_span_reg <= since_step;
            if (fall_span_wait_reg) fall_span_reg <= since_step;
        end
    end

endmodule

`default_nettype wire

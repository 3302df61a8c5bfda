`timescale 1ns / 1ps
`default_nettype none

// Per-motor angle counter: counts encoder steps all the time, restarts at zero on the motor's
// beam-break, and latches the count of the last full revolution (beam-break to beam-break) so
// the host can normalise by the measured count. It also ages the beam-break in microsecond
// ticks; a motor without a beam-break for timeout_us is reported as stalled. A count measured
// across a stall (missed beam-breaks, or a motor that stopped) is not a revolution: it is not
// latched, and rev_count keeps the last good one (the sequencer's window length).
// The count is kept in sections of SEC (16) bits: a section steps when every section below it
// carries (all ones counting up, all zeros counting down), kept in flags updated with each
// section, so no carry chain is longer than SEC bits (a long chain is the slowest path of the
// 48 MHz build).
module angle_counter #(
    parameter integer COUNTER_WIDTH = 32,
    parameter integer AGE_W = 24
) (
    input  wire                     clk,
    input  wire                     rst,
    input  wire                     step,
    input  wire                     up,
    input  wire                     beam_rise,   // strobe: the beam-break edge
    input  wire                     tick_us,     // strobe once per microsecond
    input  wire [AGE_W-1:0]         timeout_us,

    output wire [COUNTER_WIDTH-1:0] count,       // steps since the last beam-break
    output wire [COUNTER_WIDTH-1:0] rev_count,   // steps in the last full revolution
    output wire                     zeroed,      // a beam-break has been seen since reset
    output wire                     rev_valid,   // rev_count holds a full revolution
    output wire                     stalled      // no beam-break for timeout_us
);

    localparam integer SEC = 16;
    wire [COUNTER_WIDTH-1:0] count_now;     // the sections together
    reg [COUNTER_WIDTH-1:0] rev_count_reg = {COUNTER_WIDTH{1'b0}};
    reg                     zeroed_reg = 1'b0;
    reg                     rev_valid_reg = 1'b0;
    wire [AGE_W-1:0]        age_now;  // microsecond ticks since the beam-break, saturating
    reg                     stalled_reg = 1'b0;

    wire [COUNTER_WIDTH-1:0] delta = step ? (up ? {{COUNTER_WIDTH-1{1'b0}}, 1'b1}
                                                : {COUNTER_WIDTH{1'b1}})
                                          : {COUNTER_WIDTH{1'b0}};

    assign count = count_now;
    assign rev_count = rev_count_reg;
    assign zeroed = zeroed_reg;
    assign rev_valid = rev_valid_reg;
    assign stalled = stalled_reg;

    // age >= timeout from registered tests on thirds of the bits (a clock late), so no carry
    // chain is longer than a third and the verdict is two LUT levels from registers
    localparam integer T = AGE_W / 3;  // the top third takes the rest
    reg age_top_gt_reg = 1'b0;
    reg age_top_eq_reg = 1'b0;
    reg age_mid_gt_reg = 1'b0;
    reg age_mid_eq_reg = 1'b0;
    reg age_low_ge_reg = 1'b0;
    always @(posedge clk) begin
        age_top_gt_reg <= age_now[AGE_W-1:2*T] > timeout_us[AGE_W-1:2*T];
        age_top_eq_reg <= age_now[AGE_W-1:2*T] == timeout_us[AGE_W-1:2*T];
        age_mid_gt_reg <= age_now[2*T-1:T] > timeout_us[2*T-1:T];
        age_mid_eq_reg <= age_now[2*T-1:T] == timeout_us[2*T-1:T];
        age_low_ge_reg <= age_now[T-1:0] >= timeout_us[T-1:0];
        stalled_reg <= age_top_gt_reg || (age_top_eq_reg && (age_mid_gt_reg
                       || (age_mid_eq_reg && age_low_ge_reg)));
    end

    localparam integer NSEC = (COUNTER_WIDTH + SEC - 1) / SEC;
    // each section is all ones / all zeros, kept in registers updated with the section, so a
    // section's carry in is one LUT from registers: every section below it all ones (a step up)
    // or all zeros (a step down). (The top section's flags are not needed: yosys drops them.)
    /* verilator lint_off UNUSEDSIGNAL */
    wire [NSEC-1:0] all_ones;
    wire [NSEC-1:0] all_zeros;
    /* verilator lint_on UNUSEDSIGNAL */
    genvar i;
    generate
        for (i = 0; i < NSEC; i = i + 1) begin : section
            localparam integer LO = i * SEC;
            localparam integer SW = (i == NSEC - 1) ? COUNTER_WIDTH - LO : SEC;  // top: the rest
            reg [SW-1:0]  sec_reg = {SW{1'b0}};
            reg           ones_reg = 1'b0;
            reg           zeros_reg = 1'b1;
            wire [SW-1:0] inc = up ? {{(SW-1){1'b0}}, 1'b1} : {SW{1'b1}};
            wire          carry_in;
            if (i == 0) begin : lowest
                assign carry_in = 1'b1;
            end else begin : upper
                assign carry_in = up ? &all_ones[i-1:0] : &all_zeros[i-1:0];
            end
            // after a step up the section is all ones if it was 1..10 and all zeros if it was all
            // ones; after a step down, all ones from 0..00 and all zeros from 0..01: bits 1 and up
            // decide alike and bit 0 tells which
            // in two halves, bit 0 with the lower one, so each flag is three LUT levels deep
            localparam integer MH = SW / 2;
            wire          match_hi = up ? &sec_reg[SW-1:MH] : ~|sec_reg[SW-1:MH];
            wire          match_lo = up ? &sec_reg[MH-1:1] : ~|sec_reg[MH-1:1];
            wire          ones_lo = match_lo && !sec_reg[0];
            wire          zeros_lo = match_lo && sec_reg[0];
            always @(posedge clk) begin
                if (rst) sec_reg <= {SW{1'b0}};
                // a step in the same clock counts after the reset: the beam-break comes first
                else if (beam_rise) sec_reg <= delta[LO +: SW];
                else if (step && carry_in) sec_reg <= sec_reg + inc;
            end
            always @(posedge clk) begin
                if (rst || beam_rise) begin
                    ones_reg <= step && !up && !rst;                  // -1
                    zeros_reg <= !step || (i != 0 && up) || rst;      // 0, or +1 above section 0
                end else if (step && carry_in) begin
                    ones_reg <= match_hi && ones_lo;
                    zeros_reg <= match_hi && zeros_lo;
                end
            end
            assign count_now[LO +: SW] = sec_reg;
            assign all_ones[i] = ones_reg;
            assign all_zeros[i] = zeros_reg;
        end
    endgenerate

    // The revolution in progress is one to latch: it began at a beam-break and the motor has
    // not been reported stalled since. stalled_reg follows a restart two clocks late (its
    // registered compares), so it is not looked at in those two clocks.
    reg       rev_clean_reg = 1'b0;
    reg [1:0] restarted_reg = 2'b00;  // a reset or beam-break one, two clocks ago
    always @(posedge clk) begin
        restarted_reg <= {restarted_reg[0], rst || beam_rise};
        if (rst) rev_clean_reg <= 1'b0;
        else if (beam_rise) rev_clean_reg <= 1'b1;
        else if (stalled_reg && !(|restarted_reg)) rev_clean_reg <= 1'b0;
    end

    always @(posedge clk) begin
        if (rst) begin
            zeroed_reg <= 1'b0;
            rev_valid_reg <= 1'b0;
        end else if (beam_rise) begin
            if (rev_clean_reg) begin
                rev_count_reg <= count_now;
                rev_valid_reg <= 1'b1;
            end
            zeroed_reg <= 1'b1;
        end
    end

    // The age counts microsecond ticks in two halves, the upper one stepping when the lower one
    // is all ones; each half's "all ones" is kept in a register updated with the half, and
    // whether each half may step at the next tick is registered from them, so the enables are
    // one LUT from registers and no carry chain is longer than a half. Ticks are at least two
    // clocks apart (the divider in ccpu_top), so those registers have settled at every tick.
    localparam integer AH = AGE_W / 2;
    reg  [AH-1:0]       age_lo_reg = {AH{1'b0}};
    reg  [AGE_W-AH-1:0] age_hi_reg = {(AGE_W-AH){1'b0}};
    reg                 lo_full_reg = 1'b0;
    reg                 hi_full_reg = 1'b0;
    reg                 lo_may_reg = 1'b0;   // the age is below its maximum
    reg                 hi_may_reg = 1'b0;   // the lower half carries at the next tick
    wire                restart = rst || beam_rise;
    always @(posedge clk) begin
        lo_may_reg <= !restart && !(lo_full_reg && hi_full_reg);  // saturates
        hi_may_reg <= !restart && lo_full_reg && !hi_full_reg;
    end
    always @(posedge clk) begin
        if (restart) begin
            age_lo_reg <= {AH{1'b0}};
            lo_full_reg <= 1'b0;
        end else if (tick_us && lo_may_reg) begin
            age_lo_reg <= age_lo_reg + 1'b1;
            lo_full_reg <= (age_lo_reg == {{(AH-1){1'b1}}, 1'b0});
        end
    end
    always @(posedge clk) begin
        if (restart) begin
            age_hi_reg <= {(AGE_W-AH){1'b0}};
            hi_full_reg <= 1'b0;
        end else if (tick_us && hi_may_reg) begin
            age_hi_reg <= age_hi_reg + 1'b1;
            hi_full_reg <= (age_hi_reg == {{(AGE_W-AH-1){1'b1}}, 1'b0});
        end
    end
    assign age_now = {age_hi_reg, age_lo_reg};

`ifdef FORMAL
    // The count moves by the step's delta and by nothing else between resets and beam-breaks,
    // and each section's flags equal what they shadow: ones_reg is the section all ones,
    // zeros_reg all zeros (the carries are taken from them). Any inputs, any reset.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);

    generate
        for (i = 0; i < NSEC; i = i + 1) begin : f_section
            localparam integer LO = i * SEC;
            localparam integer SW = (i == NSEC - 1) ? COUNTER_WIDTH - LO : SEC;
            always @(*) begin
                assert (all_ones[i] == &count_now[LO +: SW]);
                assert (all_zeros[i] == ~|count_now[LO +: SW]);
            end
        end
    endgenerate
    always @(posedge clk) if (f_past_valid) begin
        if ($past(rst)) assert (count == {COUNTER_WIDTH{1'b0}});
        else if ($past(beam_rise)) assert (count == $past(delta));
        else assert (count == $past(count) + $past(delta));
    end

    // rev_count changes only to a count measured between two consecutive beam-breaks with no
    // stall reported between them (f_clean, from the stalled output: once it has settled, two
    // clocks after a restart), and rev_valid says one was latched; otherwise it keeps its value.
    reg [1:0] f_settle = 2'd2;  // clocks since a reset or beam-break, saturating at 2
    reg       f_clean = 1'b0;
    reg       f_latched = 1'b0;
    always @(posedge clk) begin
        f_settle <= (rst || beam_rise) ? 2'd0 : (f_settle == 2'd2) ? 2'd2 : f_settle + 2'd1;
        if (rst) f_clean <= 1'b0;
        else if (beam_rise) f_clean <= 1'b1;
        else if (stalled && f_settle == 2'd2) f_clean <= 1'b0;
        if (rst) f_latched <= 1'b0;
        else if (beam_rise && f_clean) f_latched <= 1'b1;
    end
    always @(posedge clk) if (f_past_valid) begin
        if (!$past(rst) && $past(beam_rise) && $past(f_clean))
            assert (rev_count == $past(count));
        else
            assert (rev_count == $past(rev_count));
    end
    always @(*) if (f_past_valid) begin
        assert (rev_valid == f_latched);
        // the lemmas induction needs: the settling shadows agree
        assert (rev_clean_reg == f_clean);
        assert (restarted_reg == ((f_settle == 2'd0) ? 2'b01 : (f_settle == 2'd1) ? 2'b10
                                                                 : 2'b00)
                || (f_settle == 2'd0 && restarted_reg == 2'b11));
    end
`endif

endmodule

`default_nettype wire

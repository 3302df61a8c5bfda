`timescale 1ns / 1ps
`default_nettype none

// Laser sequencer (the thesis's Section 5.3 machine, generalised). Only one laser is on at a
// time, so photodiode pulses always belong to the active laser.
//   acquisition: each enabled laser in turn is switched on for one revolution of its own motor
//     (the latched revolution count, counted in steps from wherever the motor is: the counters
//     run all the time, so there is no wait for a beam-break first);
//   tracking: a laser is switched on only while its motor's count is inside the window the host
//     set, whichever laser's window comes first; a window that is busy is served next turn.
// A window is extended while a pulse is still open (bounded by DRAIN_STEPS). A stalled motor,
// a window that never comes, or a window without a pulse still yields a CAPTURE frame with flags,
// and the machine moves on: no state waits without a bound.
// For timing, every per-motor input is looked at through a register that follows active_reg a
// clock behind (S_SEL waits for it after active_reg changes), the mode is decoded into
// registers, window edges are registered equality tests, the window counter keeps a registered
// zero flag per section, and the drain counter counts down to -1 so that its end is a sign bit.
// Photodiode edges are taken only once the laser has been on for SWITCH_ON_CLOCKS (longer than
// the input path's latency): a pulse already crossing the photodiode when the laser switches on
// would start at the switch-on, not at the beam's edge. An acquisition window counts its
// revolution in the steps the captures accept, so a pulse cut by the switch-on comes round
// again before it closes.
module laser_sequencer #(
    parameter integer LASERS = 3,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer COUNTS_PER_REV = 20504,  // window length until a revolution is latched
    parameter integer DRAIN_STEPS = 1024,
    parameter integer SWITCH_ON_CLOCKS = 32  // > the photodiode input path's latency
) (
    input  wire                            clk,
    input  wire                            rst,
    input  wire [7:0]                      mode,
    input  wire [LASERS-1:0]               laser_mask,

    // per motor
    input  wire [LASERS-1:0]               zeroed,
    input  wire [LASERS-1:0]               stalled,
    input  wire [LASERS-1:0]               rev_valid,
    input  wire [LASERS-1:0]               steps,
    input  wire [LASERS-1:0]               beam_rise,
    input  wire [LASERS-1:0]               illegal,
    input  wire [LASERS*COUNTER_WIDTH-1:0] counts,
    input  wire [LASERS*COUNTER_WIDTH-1:0] rev_counts,
    input  wire [LASERS*COUNTER_WIDTH-1:0] win_lo,
    input  wire [LASERS*COUNTER_WIDTH-1:0] win_hi,

    // photodiode captures
    input  wire                            capture_busy,
    input  wire                            capture_hit,
    input  wire                            capture_reflection,
    output wire                            capture_clear,
    output wire                            capture_accept,

    // frame writer
    output wire                            frame_start,   // strobe: write a CAPTURE frame
    input  wire                            frame_done,
    output wire [7:0]                      flags,
    output wire [COUNTER_WIDTH-1:0]        start_count,

    output wire [LASERS-1:0]               laser_en,
    output wire [$clog2(LASERS)-1:0]       active,

    // the active motor's count, step and revolution count, registered: a clock behind
    // `active` and the per-motor inputs (the photodiode captures use them too)
    output wire [COUNTER_WIDTH-1:0]        active_count,
    output wire                            active_step,
    output wire [COUNTER_WIDTH-1:0]        active_rev
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    localparam integer W = COUNTER_WIDTH;
    localparam integer AI = $clog2(LASERS);
    localparam [AI-1:0] LAST_LASER = LASERS[AI-1:0] - 1'b1;
    localparam [3:0] S_IDLE = 4'd0, S_NEXT = 4'd1, S_PICK = 4'd2, S_ON = 4'd3, S_DRAIN = 4'd4,
                     S_OFF = 4'd5, S_WRITE = 4'd6, S_WATCH = 4'd7, S_OPEN = 4'd8, S_SEL = 4'd9;
    localparam integer DW = $clog2(DRAIN_STEPS) + 1;  // drain counter with its sign bit
    localparam integer GW = $clog2(SWITCH_ON_CLOCKS) + 1;

    reg [3:0]        state_reg;  // no initial value: reset sets it, and yosys then recodes the FSM
    // state_reg == S_ON, kept beside it: the switch-on wait, the accept and the window counter
    // look at one flip-flop instead of a decoded state
    reg              on_reg = 1'b0;
    reg [AI-1:0]     active_reg = {AI{1'b0}};
    reg [LASERS-1:0] laser_en_reg = {LASERS{1'b0}};
    reg              clear_reg = 1'b0;
    reg              start_reg = 1'b0;
    reg              tracking_reg = 1'b0;     // the current window is a tracking window
    reg [7:0]        flags_reg = 8'd0;
    reg [W-1:0]      start_count_reg = {W{1'b0}};
    reg              missing_reg = 1'b0;         // tracking: report a window that never came
    reg [DW-1:0]     drain_reg = {DW{1'b0}};     // steps of extension left - 1, sign bit
    reg [GW-1:0]     guard_reg = {GW{1'b0}};     // switch-on clocks left - 1, sign bit
    wire             listening = guard_reg[GW-1];
    reg [LASERS-1:0] served_reg = {LASERS{1'b0}};  // window already taken this pass
    // beam-breaks since last served, per laser as a thermometer: bit 2l one, bit 2l+1 two or more
    reg [2*LASERS-1:0] missed_reg = {(2*LASERS){1'b0}};

    // the mode, decoded a clock late (it changes only by command)
    reg mode_acq_reg = 1'b0;
    reg mode_track_reg = 1'b0;
    always @(posedge clk) begin
        mode_acq_reg <= (mode == CCPU_MODE_ACQUISITION);
        mode_track_reg <= (mode == CCPU_MODE_TRACKING);
    end
    wire tracking = mode_track_reg;

    // the active motor, registered
    reg [W-1:0] act_count_reg = {W{1'b0}};
    reg [W-1:0] act_rev_reg = {W{1'b0}};
    reg         act_step_reg = 1'b0;
    reg         act_illegal_reg = 1'b0;
    reg         act_stalled_reg = 1'b0;
    reg         act_rev_valid_reg = 1'b0;
    reg         act_masked_reg = 1'b0;      // not enabled in laser_mask
    reg         act_go_reg = 1'b0;          // enabled, not stalled, zeroed: S_PICK switches on
    reg         act_in_window_reg = 1'b0;
    reg [LASERS-1:0] in_window = {LASERS{1'b0}};
    always @(posedge clk) begin
        act_count_reg <= counts[active_reg*W +: W];
        act_rev_reg <= rev_counts[active_reg*W +: W];
        act_step_reg <= steps[active_reg];
        act_illegal_reg <= illegal[active_reg];
        act_stalled_reg <= stalled[active_reg];
        act_rev_valid_reg <= rev_valid[active_reg];
        act_masked_reg <= !laser_mask[active_reg];
        act_go_reg <= laser_mask[active_reg] && !stalled[active_reg] && zeroed[active_reg];
        act_in_window_reg <= in_window[active_reg];
    end

    // the switch-on wait counts down in S_ON and is reloaded in every other state, so it is full
    // when S_ON begins and its enable is a single LUT
    always @(posedge clk) begin
        if (!on_reg) guard_reg <= SWITCH_ON_CLOCKS[GW-1:0] - 1'b1;
        else if (!listening) guard_reg <= guard_reg - 1'b1;
    end

    assign capture_clear = clear_reg;
    // registered for the captures' sake (their enables are far away): a clock late at both ends
    reg accept_reg = 1'b0;
    always @(posedge clk) accept_reg <= on_reg && listening;
    assign capture_accept = accept_reg;
    assign frame_start = start_reg;
    assign flags = flags_reg;
    assign start_count = start_count_reg;
    assign laser_en = laser_en_reg;

    // the active laser is on through ON and DRAIN: registered from the state, so it follows a
    // clock behind (on for the same clocks; the switch-on wait covers the delay)
    wire laser_state = on_reg || (state_reg == S_DRAIN);
    always @(posedge clk) begin
        if (rst || !laser_state) laser_en_reg <= {LASERS{1'b0}};
        else laser_en_reg <= {{(LASERS-1){1'b0}}, 1'b1} << active_reg;
    end
    assign active = active_reg;
    assign active_count = act_count_reg;
    assign active_step = act_step_reg;
    assign active_rev = act_rev_reg;

    // tracking windows: [lo, hi), or wrapping past zero when lo > hi. Counts move one step at a
    // time, so a motor is inside its window from the clock its count equals lo until it
    // equals hi: two equality tests instead of two magnitude comparisons per laser, each
    // registered in bytes (two LUT levels from the counter) and the bytes ANDed where the
    // window flag is kept (the window follows the count two clocks behind).
    localparam integer NQ = (W + 7) / 8;
    genvar g;
    genvar q;
    generate
        for (g = 0; g < LASERS; g = g + 1) begin : window
            wire [NQ-1:0] lo_eq;
            wire [NQ-1:0] hi_eq;
            for (q = 0; q < NQ; q = q + 1) begin : part
                localparam integer LO = g * W + 8 * q;
                localparam integer QW = (W - 8 * q < 8) ? W - 8 * q : 8;
                reg lo_eq_reg = 1'b0;
                reg hi_eq_reg = 1'b0;
                always @(posedge clk) begin
                    lo_eq_reg <= (counts[LO +: QW] == win_lo[LO +: QW]);
                    hi_eq_reg <= (counts[LO +: QW] == win_hi[LO +: QW]);
                end
                assign lo_eq[q] = lo_eq_reg;
                assign hi_eq[q] = hi_eq_reg;
            end
            always @(posedge clk) begin
                if (rst || &hi_eq) in_window[g] <= 1'b0;
                else if (&lo_eq) in_window[g] <= 1'b1;
            end
        end
    endgenerate

    // Acquisition window length: loaded in S_PICK with the revolution, then less one for every
    // step the captures accept (accept_reg: from a clock after the switch-on until a clock
    // after S_ON, a register, so the counter's enable is one LUT from registers); the window
    // ends when it reaches zero. Down-counted in sections of 16 bits, each taking the borrow
    // when every bit below it is zero, so no carry chain is longer than 16 bits.
    localparam integer SEC = 16;
    wire [W-1:0] window_len = act_rev_valid_reg ? act_rev_reg : COUNTS_PER_REV[W-1:0];
    wire         rem_load = (state_reg == S_PICK);
    // accept_reg && act_step_reg, in a register of its own (the captures' accept keeps its
    // fan-out to itself)
    reg          rem_dec_reg = 1'b0;
    always @(posedge clk) rem_dec_reg <= on_reg && listening && steps[active_reg];
    wire         rem_dec = rem_dec_reg;
    localparam integer NSEC = (W / SEC > 0) ? W / SEC : 1;
    // each section's "is zero", kept in a register updated with the section (exact, so the
    // borrow into the section above and the window's end are one LUT from registers)
    wire [NSEC-1:0] sec_zero;
    genvar i;
    generate
        for (i = 0; i < NSEC; i = i + 1) begin : remaining
            localparam integer LO = i * SEC;
            localparam integer SW = (i == NSEC - 1) ? W - LO : SEC;  // the top takes the rest
            reg [SW-1:0] sec_reg = {SW{1'b0}};
            reg          zero_reg = 1'b1;
            wire         borrow_in;
            if (i == 0) begin : lowest
                assign borrow_in = 1'b1;
            end else begin : upper
                assign borrow_in = &sec_zero[i-1:0];
            end
            always @(posedge clk) begin
                if (rem_load) begin
                    sec_reg <= window_len[LO +: SW];
                    zero_reg <= (window_len[LO +: SW] == {SW{1'b0}});
                end else if (rem_dec && borrow_in) begin
                    sec_reg <= sec_reg - 1'b1;
                    zero_reg <= (sec_reg == {{(SW-1){1'b0}}, 1'b1});
                end
            end
            assign sec_zero[i] = zero_reg;
        end
    endgenerate
    wire window_done = &sec_zero;  // acquisition: the revolution's last step has been counted

    // S_ON's end, decided a clock ahead into registers (the laser stays on a clock longer): the
    // motor stalled, the tracking window closed or the acquisition revolution is counted.
    // Looked at only from S_ON's second clock, so a value left from before S_ON never counts.
    reg on_end_reg = 1'b0;
    reg on_stall_reg = 1'b0;
    always @(posedge clk) begin
        on_stall_reg <= on_reg && act_stalled_reg;
        on_end_reg <= on_reg && (act_stalled_reg || (tracking_reg ? !act_in_window_reg
                                                                  : window_done));
    end

    // lowest-numbered laser whose window is open now, and one whose window never came;
    // registered (a clock late) to keep the priority logic off the state machine's path
    reg          open_found = 1'b0;
    reg [AI-1:0] open_pick = {AI{1'b0}};
    reg          miss_found = 1'b0;
    reg [AI-1:0] miss_pick = {AI{1'b0}};
    // a motor whose window may be served: enabled, zeroed, not stalled (these change slowly;
    // registered so the priority logic starts at registers)
    reg [LASERS-1:0] usable_reg = {LASERS{1'b0}};
    always @(posedge clk) usable_reg <= laser_mask & zeroed & ~stalled;
    integer l;
    always @(posedge clk) begin
        open_found <= 1'b0;
        open_pick <= {AI{1'b0}};
        miss_found <= 1'b0;
        miss_pick <= {AI{1'b0}};
        for (l = LASERS - 1; l >= 0; l = l - 1) begin
            if (usable_reg[l] && in_window[l] && !served_reg[l]) begin
                open_found <= 1'b1;
                open_pick <= l[AI-1:0];
            end
            if (laser_mask[l] && missed_reg[2*l+1]) begin
                miss_found <= 1'b1;
                miss_pick <= l[AI-1:0];
            end
        end
    end

    // which window the machine takes in S_WATCH (the same conditions as there)
    wire watching = (state_reg == S_WATCH) && tracking;
    wire take_open = watching && open_found;
    wire take_miss = watching && !open_found && miss_found;
    generate
        for (g = 0; g < LASERS; g = g + 1) begin : served_missed
            // registered: served and missed follow S_WATCH's choice a clock later, long before
            // the machine is back in S_WATCH to look at them
            reg served_now_reg = 1'b0;
            reg taken_reg = 1'b0;
            always @(posedge clk) begin
                served_now_reg <= take_open && open_pick == g;
                taken_reg <= (take_open && open_pick == g) || (take_miss && miss_pick == g);
            end
            wire taken = taken_reg;
            always @(posedge clk) begin
                if (rst) begin
                    served_reg[g] <= 1'b0;
                    missed_reg[2*g +: 2] <= 2'd0;
                end else begin
                    if (served_now_reg) served_reg[g] <= 1'b1;
                    else if (!in_window[g] && !laser_en_reg[g]) served_reg[g] <= 1'b0;
                    if (taken || !tracking) missed_reg[2*g +: 2] <= 2'd0;
                    else if (beam_rise[g]) missed_reg[2*g +: 2] <= {missed_reg[2*g], 1'b1};
                end
            end
        end
    endgenerate

    // on_reg is S_ON, in a flag of its own: it is set as S_PICK or S_OPEN switches on and
    // cleared as S_ON ends (on_end_reg is only ever set in S_ON). Its next value is two LUT
    // levels from terms kept as nets (left to itself, synthesis took three).
    (* keep *) wire on_from_pick = (state_reg == S_PICK) && mode_acq_reg && act_go_reg && !rst;
    (* keep *) wire on_stays = ((state_reg == S_OPEN) && !missing_reg) || (on_reg && !on_end_reg);
    always @(posedge clk) on_reg <= on_from_pick || (on_stays && !rst);

    always @(posedge clk) begin
        clear_reg <= 1'b0;
        start_reg <= 1'b0;
        case (state_reg)
            S_IDLE: begin
                if (mode_acq_reg) state_reg <= S_NEXT;
                else if (tracking) state_reg <= S_WATCH;
            end
            S_NEXT: begin
                active_reg <= (active_reg == LAST_LASER) ? {AI{1'b0}} : active_reg + 1'b1;
                tracking_reg <= 1'b0;
                state_reg <= S_SEL;
            end
            S_SEL: begin
                // active_reg changed last clock: the act_* registers follow it now
                state_reg <= tracking_reg ? S_OPEN : S_PICK;
            end
            S_PICK: begin
                flags_reg <= 8'd0;
                start_count_reg <= act_count_reg;
                // the switch-on first: its condition is one registered flag (act_go_reg)
                if (mode_acq_reg && act_go_reg) begin
                    clear_reg <= 1'b1;
                    state_reg <= S_ON;
                end else if (!mode_acq_reg) begin
                    state_reg <= S_IDLE;
                end else if (act_masked_reg) begin
                    state_reg <= S_NEXT;
                end else if (act_stalled_reg) begin
                    // no window: nothing hit (the captures' hit is still the last window's
                    // until the clear reaches them)
                    flags_reg[CCPU_CAPTURE_FLAG_STALL[2:0]] <= 1'b1;
                    flags_reg[CCPU_CAPTURE_FLAG_NO_HIT[2:0]] <= 1'b1;
                    clear_reg <= 1'b1;
                    state_reg <= S_OFF;
                end
                // else: the motor has not passed its beam-break yet; it will, or it stalls
            end
            S_WATCH: begin
                flags_reg <= 8'd0;
                flags_reg[CCPU_CAPTURE_FLAG_TRACKING[2:0]] <= 1'b1;
                tracking_reg <= 1'b1;
                if (!tracking) begin
                    state_reg <= S_IDLE;
                end else if (open_found) begin
                    active_reg <= open_pick;
                    missing_reg <= 1'b0;
                    state_reg <= S_SEL;
                end else if (miss_found) begin
                    active_reg <= miss_pick;
                    missing_reg <= 1'b1;
                    state_reg <= S_SEL;
                end
            end
            S_OPEN: begin
                // active_reg is settled: its count is the window's start
                start_count_reg <= act_count_reg;
                clear_reg <= 1'b1;
                if (missing_reg) begin
                    flags_reg[CCPU_CAPTURE_FLAG_MISSED[2:0]] <= 1'b1;
                    flags_reg[CCPU_CAPTURE_FLAG_NO_HIT[2:0]] <= 1'b1;  // no window, as above
                    state_reg <= S_OFF;
                end else begin
                    state_reg <= S_ON;
                end
            end
            S_ON: begin
                if (act_illegal_reg) flags_reg[CCPU_CAPTURE_FLAG_ILLEGAL[2:0]] <= 1'b1;
                drain_reg <= DRAIN_STEPS[DW-1:0] - 1'b1;
                if (on_end_reg) begin
                    if (on_stall_reg) flags_reg[CCPU_CAPTURE_FLAG_STALL[2:0]] <= 1'b1;
                    state_reg <= S_DRAIN;
                end
            end
            S_DRAIN: begin
                if (act_step_reg) drain_reg <= drain_reg - 1'b1;
                if (act_illegal_reg) flags_reg[CCPU_CAPTURE_FLAG_ILLEGAL[2:0]] <= 1'b1;
                if (!capture_busy) begin
                    state_reg <= S_OFF;
                end else if (drain_reg[DW-1] || act_stalled_reg) begin
                    flags_reg[CCPU_CAPTURE_FLAG_DRAIN_CUT[2:0]] <= 1'b1;
                    state_reg <= S_OFF;
                end
            end
            S_OFF: begin
                if (!capture_hit) flags_reg[CCPU_CAPTURE_FLAG_NO_HIT[2:0]] <= 1'b1;
                if (capture_reflection) flags_reg[CCPU_CAPTURE_FLAG_REFLECTION[2:0]] <= 1'b1;
                start_reg <= 1'b1;
                state_reg <= S_WRITE;
            end
            S_WRITE: begin
                if (frame_done) state_reg <= tracking_reg ? S_WATCH : S_NEXT;
            end
            default: state_reg <= S_IDLE;
        endcase
        // last, and only on the control registers: the reset stays off the data enables
        if (rst) begin
            state_reg <= S_IDLE;
            active_reg <= {AI{1'b0}};
        end
    end

`ifdef FORMAL
    // The shadows, on every clock, for any inputs: on_reg is state_reg == S_ON; the mode
    // flags, the laser enables and the captures' accept follow what they are registered from a
    // clock later; each window-counter section's zero flag is its section == 0.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);

    always @(*) if (f_past_valid) begin
        assert (on_reg == (state_reg == S_ON));
        assert (state_reg <= S_SEL);
    end
    always @(posedge clk) if (f_past_valid) begin
        assert (mode_acq_reg == ($past(mode) == CCPU_MODE_ACQUISITION));
        assert (mode_track_reg == ($past(mode) == CCPU_MODE_TRACKING));
        assert (accept_reg == $past(on_reg && listening));
        if ($past(rst) || !$past(laser_state)) assert (laser_en == {LASERS{1'b0}});
        else assert (laser_en == ({{(LASERS-1){1'b0}}, 1'b1} << $past(active_reg)));
    end
    generate
        for (i = 0; i < NSEC; i = i + 1) begin : f_remaining
            always @(*) assert (sec_zero[i] == (remaining[i].sec_reg == 0));
        end
    endgenerate

`ifdef LASER_SEQUENCER_PROGRESS
    // No state waits without a bound, in acquisition: with a frame writer that answers within
    // F_WRITE clocks and motors that step and pass their beam-break, or are reported stalled
    // (the angle counter's timeout), within F_QUIET clocks, every state is left within its bound below, so each
    // enabled laser's window comes, or its stall is reported, in a bounded time.
    localparam integer F_WRITE = 3;
    localparam integer F_QUIET = 3;
    always @(*) begin
        assume (mode == CCPU_MODE_ACQUISITION);
        assume (laser_mask != {LASERS{1'b0}});
        if (f_past_valid) assume (!rst);  // the reset at the start only
    end
    always @(posedge clk) if (f_past_valid) assume (laser_mask == $past(laser_mask));
    reg [3:0] f_write_wait = 4'd0;
    always @(posedge clk) f_write_wait <= (frame_start || (f_write_wait != 0 && !frame_done))
                                          ? f_write_wait + 4'd1 : 4'd0;
    always @(*) if (f_write_wait >= F_WRITE) assume (frame_done);
    always @(*) if (frame_done) assume (f_write_wait != 0);
    genvar f_g;
    generate
        for (f_g = 0; f_g < LASERS; f_g = f_g + 1) begin : f_motor
            reg [3:0] f_no_step = 4'd0;
            reg [3:0] f_no_beam = 4'd0;
            reg       f_zeroed = 1'b0;   // as the angle counter: a beam-break has been seen
            always @(posedge clk) begin
                if (beam_rise[f_g]) f_zeroed <= 1'b1;
                f_no_step <= steps[f_g] ? 4'd0 : (f_no_step == 4'hF) ? 4'hF : f_no_step + 4'd1;
                f_no_beam <= beam_rise[f_g] ? 4'd0 : (f_no_beam == 4'hF) ? 4'hF : f_no_beam + 4'd1;
            end
            always @(*) begin
                if (f_no_step >= F_QUIET || f_no_beam >= F_QUIET) assume (stalled[f_g]);
                assume (rev_counts[f_g*W +: W] <= COUNTS_PER_REV && rev_counts[f_g*W +: W] != 0);
                assume (zeroed[f_g] == f_zeroed);
            end
        end
    endgenerate

    // clocks in the present state
    reg [3:0] f_state_q = S_IDLE;
    reg [7:0] f_dwell_q = 8'd0;
    wire [7:0] f_dwell = (state_reg != f_state_q) ? 8'd0
                         : (f_dwell_q == 8'hFF) ? 8'hFF : f_dwell_q + 8'd1;
    always @(posedge clk) begin
        f_state_q <= state_reg;
        f_dwell_q <= f_dwell;
    end
    // S_ON: the revolution's steps (at most COUNTS_PER_REV, one each F_QUIET clocks, after the
    // switch-on wait) or a stall; S_DRAIN: DRAIN_STEPS steps or a stall
    localparam integer F_ON_MAX = SWITCH_ON_CLOCKS + (COUNTS_PER_REV + 2) * (F_QUIET + 1) + 4;
    localparam integer F_DRAIN_MAX = (DRAIN_STEPS + 1) * (F_QUIET + 1) + 4;
    always @(*) if (f_past_valid && !rst) begin
        case (state_reg)
            S_PICK: assert (f_dwell <= F_QUIET + 4);
            S_ON: assert (f_dwell <= F_ON_MAX);
            S_DRAIN: assert (f_dwell <= F_DRAIN_MAX);
            S_WRITE: assert (f_dwell <= F_WRITE + 2);
            default: assert (f_dwell <= 2);
        endcase
    end
    always @(*) cover (f_past_valid && state_reg == S_WRITE && flags_reg == 8'd0);
`endif
`endif

endmodule

`default_nettype wire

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
module laser_sequencer #(
    parameter integer LASERS = 3,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer COUNTS_PER_REV = 20504,  // window length until a revolution is latched
    parameter integer DRAIN_STEPS = 1024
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
    output wire [$clog2(LASERS)-1:0]       active
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    localparam integer W = COUNTER_WIDTH;
    localparam integer AI = $clog2(LASERS);
    localparam [AI-1:0] LAST_LASER = LASERS[AI-1:0] - 1'b1;
    localparam [3:0] S_IDLE = 4'd0, S_NEXT = 4'd1, S_PICK = 4'd2, S_ON = 4'd3, S_DRAIN = 4'd4,
                     S_OFF = 4'd5, S_WRITE = 4'd6, S_WATCH = 4'd7, S_OPEN = 4'd8;

    reg [3:0]        state_reg = S_IDLE;
    reg [AI-1:0]     active_reg = {AI{1'b0}};
    reg [LASERS-1:0] laser_en_reg = {LASERS{1'b0}};
    reg              clear_reg = 1'b0;
    reg              start_reg = 1'b0;
    reg              tracking_reg = 1'b0;     // the current window is a tracking window
    reg [7:0]        flags_reg = 8'd0;
    reg [W-1:0]      start_count_reg = {W{1'b0}};
    reg [W-1:0]      remaining_reg = {W{1'b0}};  // acquisition: steps left in the window
    reg              missing_reg = 1'b0;          // tracking: report a window that never came
    reg [15:0]       drain_reg = 16'd0;
    reg [LASERS-1:0] served_reg = {LASERS{1'b0}};  // window already taken this pass
    reg [2*LASERS-1:0] missed_reg = {(2*LASERS){1'b0}};  // beam-breaks since last served

    wire [W-1:0] active_count = counts[active_reg*W +: W];
    wire [W-1:0] active_rev = rev_counts[active_reg*W +: W];
    wire         active_step = steps[active_reg];
    wire         active_stalled = stalled[active_reg];
    wire         tracking = (mode == CCPU_MODE_TRACKING);

    assign capture_clear = clear_reg;
    assign capture_accept = (state_reg == S_ON);
    assign frame_start = start_reg;
    assign flags = flags_reg;
    assign start_count = start_count_reg;
    assign laser_en = laser_en_reg;
    assign active = active_reg;

    // tracking windows: [lo, hi), or wrapping past zero when lo > hi. Counts move one step at a
    // time, so a motor is inside its window from the clock its count equals lo until it
    // equals hi: two equality tests instead of two magnitude comparisons per laser.
    reg [LASERS-1:0] in_window = {LASERS{1'b0}};
    genvar g;
    generate
        for (g = 0; g < LASERS; g = g + 1) begin : window
            wire [W-1:0] c = counts[g*W +: W];
            always @(posedge clk) begin
                if (rst || c == win_hi[g*W +: W]) in_window[g] <= 1'b0;
                else if (c == win_lo[g*W +: W]) in_window[g] <= 1'b1;
            end
        end
    endgenerate

    // lowest-numbered laser whose window is open now, and one whose window never came;
    // registered (a clock late) to keep the priority logic off the state machine's path
    reg          open_found = 1'b0;
    reg [AI-1:0] open_pick = {AI{1'b0}};
    reg          miss_found = 1'b0;
    reg [AI-1:0] miss_pick = {AI{1'b0}};
    integer l;
    always @(posedge clk) begin
        open_found <= 1'b0;
        open_pick <= {AI{1'b0}};
        miss_found <= 1'b0;
        miss_pick <= {AI{1'b0}};
        for (l = LASERS - 1; l >= 0; l = l - 1) begin
            if (laser_mask[l] && zeroed[l] && !stalled[l] && in_window[l] && !served_reg[l]) begin
                open_found <= 1'b1;
                open_pick <= l[AI-1:0];
            end
            if (laser_mask[l] && missed_reg[2*l+1]) begin
                miss_found <= 1'b1;
                miss_pick <= l[AI-1:0];
            end
        end
    end

    integer m;
    always @(posedge clk) begin
        clear_reg <= 1'b0;
        start_reg <= 1'b0;
        if (rst) begin
            state_reg <= S_IDLE;
            active_reg <= {AI{1'b0}};
            laser_en_reg <= {LASERS{1'b0}};
            served_reg <= {LASERS{1'b0}};
            missed_reg <= {(2*LASERS){1'b0}};
        end else begin
            // windows and beam-breaks only change when a motor steps
            if (steps != 0 || beam_rise != 0) begin
                for (m = 0; m < LASERS; m = m + 1) begin
                    if (!in_window[m] && !(laser_en_reg[m])) served_reg[m] <= 1'b0;
                    if (!tracking) missed_reg[2*m +: 2] <= 2'd0;
                    else if (beam_rise[m] && missed_reg[2*m +: 2] != 2'd3)
                        missed_reg[2*m +: 2] <= missed_reg[2*m +: 2] + 2'd1;
                end
            end
            case (state_reg)
                S_IDLE: begin
                    laser_en_reg <= {LASERS{1'b0}};
                    if (mode == CCPU_MODE_ACQUISITION) state_reg <= S_NEXT;
                    else if (tracking) state_reg <= S_WATCH;
                end
                S_NEXT: begin
                    active_reg <= (active_reg == LAST_LASER) ? {AI{1'b0}} : active_reg + 1'b1;
                    state_reg <= S_PICK;
                end
                S_PICK: begin
                    flags_reg <= 8'd0;
                    tracking_reg <= 1'b0;
                    start_count_reg <= active_count;
                    if (mode != CCPU_MODE_ACQUISITION) begin
                        state_reg <= S_IDLE;
                    end else if (!laser_mask[active_reg]) begin
                        state_reg <= S_NEXT;
                    end else if (active_stalled) begin
                        flags_reg[CCPU_CAPTURE_FLAG_STALL[2:0]] <= 1'b1;
                        clear_reg <= 1'b1;
                        state_reg <= S_OFF;
                    end else if (zeroed[active_reg]) begin
                        clear_reg <= 1'b1;
                        laser_en_reg <= {{(LASERS-1){1'b0}}, 1'b1} << active_reg;
                        remaining_reg <= rev_valid[active_reg] ? active_rev
                                                               : COUNTS_PER_REV[W-1:0];
                        state_reg <= S_ON;
                    end
                    // else: the motor has not passed its beam-break yet; it will, or it stalls
                end
                S_WATCH: begin
                    laser_en_reg <= {LASERS{1'b0}};
                    flags_reg <= 8'd0;
                    flags_reg[CCPU_CAPTURE_FLAG_TRACKING[2:0]] <= 1'b1;
                    tracking_reg <= 1'b1;
                    if (!tracking) begin
                        state_reg <= S_IDLE;
                    end else if (open_found) begin
                        active_reg <= open_pick;
                        served_reg[open_pick] <= 1'b1;
                        missed_reg[2*open_pick +: 2] <= 2'd0;
                        missing_reg <= 1'b0;
                        state_reg <= S_OPEN;
                    end else if (miss_found) begin
                        active_reg <= miss_pick;
                        missed_reg[2*miss_pick +: 2] <= 2'd0;
                        missing_reg <= 1'b1;
                        state_reg <= S_OPEN;
                    end
                end
                S_OPEN: begin
                    // active_reg is settled: its count is the window's start
                    start_count_reg <= active_count;
                    clear_reg <= 1'b1;
                    if (missing_reg) begin
                        flags_reg[CCPU_CAPTURE_FLAG_MISSED[2:0]] <= 1'b1;
                        state_reg <= S_OFF;
                    end else begin
                        laser_en_reg <= {{(LASERS-1){1'b0}}, 1'b1} << active_reg;
                        state_reg <= S_ON;
                    end
                end
                S_ON: begin
                    if (active_step) remaining_reg <= remaining_reg - 1'b1;
                    if (illegal[active_reg]) flags_reg[CCPU_CAPTURE_FLAG_ILLEGAL[2:0]] <= 1'b1;
                    drain_reg <= 16'd0;
                    if (active_stalled) begin
                        flags_reg[CCPU_CAPTURE_FLAG_STALL[2:0]] <= 1'b1;
                        state_reg <= S_DRAIN;
                    end else if (tracking_reg ? !in_window[active_reg]
                                              : (remaining_reg == {W{1'b0}})) begin
                        state_reg <= S_DRAIN;
                    end
                end
                S_DRAIN: begin
                    if (active_step) drain_reg <= drain_reg + 16'd1;
                    if (illegal[active_reg]) flags_reg[CCPU_CAPTURE_FLAG_ILLEGAL[2:0]] <= 1'b1;
                    if (!capture_busy) begin
                        state_reg <= S_OFF;
                    end else if (drain_reg >= DRAIN_STEPS[15:0] || active_stalled) begin
                        flags_reg[CCPU_CAPTURE_FLAG_DRAIN_CUT[2:0]] <= 1'b1;
                        state_reg <= S_OFF;
                    end
                end
                S_OFF: begin
                    laser_en_reg <= {LASERS{1'b0}};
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
        end
    end

endmodule

`default_nettype wire

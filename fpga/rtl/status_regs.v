`timescale 1ns / 1ps
`default_nettype none

// STATUS bookkeeping: when the next STATUS is due, and what it reports. A STATUS is due once a
// period, after every accepted command, on request and when a motor's stall state or a
// photodiode's stuck state changes; the faults seen since the last STATUS are kept as sticky
// bits and snapshotted (faults) when the frame writer takes the STATUS (take), then cleared.
// The counters wrap at 255. A photodiode lit as a window closes is stuck (PHOTO_STUCK_p): the
// sequencer drains every pulse that opened in the window before it closes it, so what is lit
// then has been lit past the drain, longer than any beam's pulse; the state is sampled at
// each window's end (window_end), so it clears at the first window that ends with it dark.
module status_regs #(
    parameter integer LASERS = 3,
    parameter integer PHOTOS = 4,  // STATUS has PHOTO_STUCK bits for the first four
    parameter integer STATUS_PERIOD_US = 100_000
) (
    input  wire              clk,
    input  wire              rst,
    input  wire              tick_us,
    input  wire [LASERS-1:0] stalled,
    input  wire [LASERS-1:0] illegal,
    input  wire              cmd_ok,
    input  wire              cmd_error,
    input  wire              status_request,
    input  wire              take,      // strobe: the writer starts a STATUS from faults
    input  wire              dropped,   // strobe: the writer dropped a CAPTURE (queue full)
    input  wire              window_end,  // strobe: a window closed (its CAPTURE starts)
    input  wire [PHOTOS-1:0] photo_lit,   // the photodiodes' filtered levels

    output wire              due,
    output wire [15:0]       faults,    // the snapshot for the STATUS being written
    output wire [7:0]        cmds_ok,
    output wire [7:0]        cmd_errors,
    output wire [7:0]        frames_dropped
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    localparam integer STATUS_W = $clog2(STATUS_PERIOD_US + 1);

    // S_DUE: a STATUS is owed (from reset on: one STATUS right after reset)
    localparam S_WAIT = 1'b0, S_DUE = 1'b1;
    reg state_reg = S_DUE;
    reg state_next;

    reg [STATUS_W-1:0] timer_reg = {STATUS_W{1'b0}};
    reg [LASERS-1:0]   stalled_seen_reg = {LASERS{1'b0}};
    reg [LASERS-1:0]   illegal_sticky_reg = {LASERS{1'b0}};
    reg                dropped_sticky_reg = 1'b0;
    reg                cmd_err_sticky_reg = 1'b0;
    reg [7:0]          cmds_ok_reg = 8'd0;
    reg [7:0]          cmd_errors_reg = 8'd0;
    reg [7:0]          dropped_reg = 8'd0;
    reg [15:0]         faults_reg = 16'd0;
    reg                poke_reg = 1'b0;       // a command, a request or a stall change
    reg                timer_end_reg = 1'b0;  // the timer is at its last microsecond
    localparam integer SP = (PHOTOS < 4) ? PHOTOS : 4;  // photodiodes with a STATUS bit
    reg [SP-1:0]       stuck_reg = {SP{1'b0}};    // lit as the last window closed

    assign due = state_reg == S_DUE;
    assign faults = faults_reg;
    assign cmds_ok = cmds_ok_reg;
    assign cmd_errors = cmd_errors_reg;
    assign frames_dropped = dropped_reg;

    wire period_end = tick_us && timer_end_reg;

    // A cause in the clock the STATUS is taken is reported by that STATUS: the snapshot takes
    // the stall state of that clock, and the counters and last_seq are read as the frame is
    // written, later. So the take wins.
    always @(*) begin
        state_next = state_reg;
        if (period_end || poke_reg) state_next = S_DUE;
        if (take) state_next = S_WAIT;
        if (rst) state_next = S_DUE;
    end

    always @(posedge clk) state_reg <= state_next;

    always @(posedge clk) begin
        illegal_sticky_reg <= illegal_sticky_reg | illegal;
        if (cmd_ok) cmds_ok_reg <= cmds_ok_reg + 8'd1;
        if (cmd_error) begin
            cmd_errors_reg <= cmd_errors_reg + 8'd1;
            cmd_err_sticky_reg <= 1'b1;
        end
        stalled_seen_reg <= stalled;
        // both registered, so a STATUS is due a clock after its cause (the timer moves once a
        // microsecond, so its end is known long before the tick)
        timer_end_reg <= (timer_reg == STATUS_PERIOD_US[STATUS_W-1:0] - 1'b1);
        poke_reg <= cmd_ok || status_request || stalled != stalled_seen_reg
                    || (window_end && photo_lit[SP-1:0] != stuck_reg);
        if (window_end) stuck_reg <= photo_lit[SP-1:0];
        if (tick_us) timer_reg <= timer_end_reg ? {STATUS_W{1'b0}} : timer_reg + 1'b1;
        if (dropped) begin
            dropped_reg <= dropped_reg + 8'd1;
            dropped_sticky_reg <= 1'b1;
        end
        if (take) begin
            faults_reg <= 16'd0;
            faults_reg[LASERS-1:0] <= stalled;
            faults_reg[LASERS +: LASERS] <= illegal_sticky_reg | illegal;
            faults_reg[CCPU_FAULT_BIT_FRAME_DROPPED[3:0]] <= dropped_sticky_reg;
            faults_reg[CCPU_FAULT_BIT_COMMAND_ERROR[3:0]] <= cmd_err_sticky_reg;
            faults_reg[CCPU_FAULT_BIT_PHOTO_STUCK_0[3:0] +: SP] <= stuck_reg;
            illegal_sticky_reg <= {LASERS{1'b0}};
            dropped_sticky_reg <= 1'b0;
            cmd_err_sticky_reg <= 1'b0;
        end
        if (rst) begin
            timer_reg <= {STATUS_W{1'b0}};
            stalled_seen_reg <= {LASERS{1'b0}};
            stuck_reg <= {SP{1'b0}};
            illegal_sticky_reg <= {LASERS{1'b0}};
            dropped_sticky_reg <= 1'b0;
            cmd_err_sticky_reg <= 1'b0;
            cmds_ok_reg <= 8'd0;
            cmd_errors_reg <= 8'd0;
            dropped_reg <= 8'd0;
        end
    end

`ifdef FORMAL
    // The shadows: on every tick, timer_end_reg is timer_reg at its last microsecond, and
    // stalled_seen_reg is the stall state a clock ago; the timer never passes its period, so
    // a STATUS falls due every STATUS_PERIOD_US ticks exactly. Ticks are at least two clocks
    // apart and none comes the clock after a reset (us_tick restarts with the same reset).
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);
    reg f_tick_q = 1'b0;
    reg f_rst_q = 1'b1;
    always @(posedge clk) begin
        f_tick_q <= tick_us;
        f_rst_q <= rst;
    end
    always @(*) if (tick_us) assume (!f_tick_q && !f_rst_q);

    reg [LASERS-1:0] f_stalled_q = {LASERS{1'b0}};
    always @(posedge clk) f_stalled_q <= stalled;
    localparam [STATUS_W-1:0] F_LAST = STATUS_PERIOD_US[STATUS_W-1:0] - 1'b1;
    // ticks since the last period's end, counted here
    reg [STATUS_W-1:0] f_ticks = {STATUS_W{1'b0}};
    always @(posedge clk) begin
        if (rst) f_ticks <= {STATUS_W{1'b0}};
        else if (tick_us) f_ticks <= (f_ticks == F_LAST) ? {STATUS_W{1'b0}} : f_ticks + 1'b1;
    end
    always @(*) if (f_past_valid) begin
        assert (timer_reg == f_ticks);
        assert (timer_reg <= F_LAST);
        if (tick_us) assert (timer_end_reg == (timer_reg == F_LAST));
        if (tick_us) assert (period_end == (f_ticks == F_LAST));
        if (!f_rst_q) assert (stalled_seen_reg == f_stalled_q);
    end
    always @(*) cover (f_past_valid && period_end);

    // PHOTO_STUCK: the state is the photodiodes' levels at the last window's end, and a STATUS
    // reports the state of the clock it is taken in
    reg [SP-1:0] f_lit_at_end = {SP{1'b0}};
    always @(posedge clk) begin
        if (rst) f_lit_at_end <= {SP{1'b0}};
        else if (window_end) f_lit_at_end <= photo_lit[SP-1:0];
    end
    always @(*) if (f_past_valid) assert (stuck_reg == f_lit_at_end);
    always @(posedge clk) if (f_past_valid && $past(take))
        assert (faults[CCPU_FAULT_BIT_PHOTO_STUCK_0[3:0] +: SP] == $past(f_lit_at_end));
`endif

endmodule

`default_nettype wire

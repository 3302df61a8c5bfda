`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for laser_sequencer: three toy motors (a step every PERIOD_l clocks, REV steps
// per revolution, a beam-break at the wrap), one photo_capture, and a receiver that is lit while
// laser l is on and motor l's count is in [hit_at_l, hit_at_l + HIT_W). Clock generated here.
module tb_laser_sequencer #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer REV = 200,
    parameter integer HIT_W = 6,
    parameter integer SWITCH_ON = 32
) (
    input  wire        rst,
    input  wire [7:0]  mode,
    input  wire [2:0]  laser_mask,
    input  wire [2:0]  freeze,       // a frozen motor neither steps nor passes its beam-break
    input  wire [2:0]  stalled,
    input  wire [95:0] win_lo,
    input  wire [95:0] win_hi,
    input  wire [23:0] hit_at,       // 8 bits per laser; 255: this laser never hits
    output wire [2:0]  laser_en,
    output wire [1:0]  active,
    output wire        frame_start,
    output wire [7:0]  flags,
    output wire [31:0] start_count,
    output wire [95:0] counts,
    output wire [2:0]  pulses,
    output wire [31:0] rise_count,
    output wire [31:0] active_rev,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reg [2:0]  steps = 3'd0;
    reg [2:0]  beam_rise = 3'd0;
    reg [2:0]  zeroed = 3'd0;
    reg [31:0] count_mem [0:2];
    reg [7:0]  phase_mem [0:2];
    reg [3:0]  done_delay = 4'd0;
    wire [7:0] periods [0:2];
    assign periods[0] = 8'd10;
    assign periods[1] = 8'd11;
    assign periods[2] = 8'd9;

    integer m;
    initial begin
        for (m = 0; m < 3; m = m + 1) begin
            count_mem[m] = 32'd0;
            phase_mem[m] = 8'd0;
        end
    end
    always @(posedge clk) begin
        for (m = 0; m < 3; m = m + 1) begin
            steps[m] <= 1'b0;
            beam_rise[m] <= 1'b0;
            if (!freeze[m]) begin
                phase_mem[m] <= (phase_mem[m] == periods[m] - 1) ? 8'd0 : phase_mem[m] + 8'd1;
                if (phase_mem[m] == periods[m] - 1) begin
                    steps[m] <= 1'b1;
                    if (count_mem[m] == REV - 1) begin
                        count_mem[m] <= 32'd0;
                        beam_rise[m] <= 1'b1;
                        zeroed[m] <= 1'b1;
                    end else begin
                        count_mem[m] <= count_mem[m] + 32'd1;
                    end
                end
            end
        end
    end
    assign counts = {count_mem[2], count_mem[1], count_mem[0]};

    // the receiver
    wire [31:0] act_count = count_mem[active];
    wire [7:0]  act_hit = hit_at[8*active +: 8];
    wire        lit = laser_en[active] && act_hit != 8'hFF
                      && act_count >= {24'd0, act_hit} && act_count < {24'd0, act_hit} + HIT_W;
    // the capture sees the sequencer's registered view of the active motor, a clock behind the
    // motors, so the receiver's edges are delayed by that clock too (as in ccpu_top)
    wire [31:0] seq_count;
    wire        seq_step;
    reg         lit_reg = 1'b0;
    reg [15:0]  since_step = 16'd1;
    always @(posedge clk) begin
        lit_reg <= lit;
        since_step <= seq_step ? 16'd1 : since_step + 16'd1;
    end

    wire clear;
    wire accept;
    wire busy;
    wire hit;
    wire frame_done = (done_delay == 4'd1);
    always @(posedge clk) done_delay <= frame_start ? 4'd4 : (done_delay != 0 ? done_delay - 1 : 0);

    laser_sequencer #(.LASERS(3), .COUNTER_WIDTH(32), .COUNTS_PER_REV(REV), .DRAIN_STEPS(16),
                      .SWITCH_ON_CLOCKS(SWITCH_ON)) dut (
        .clk(clk), .rst(rst), .mode(mode), .laser_mask(laser_mask),
        .zeroed(zeroed), .stalled(stalled), .rev_valid(zeroed), .steps(steps),
        .beam_rise(beam_rise), .illegal(3'd0), .counts(counts),
        .rev_counts({REV[31:0], REV[31:0], REV[31:0]}), .win_lo(win_lo), .win_hi(win_hi),
        .capture_busy(busy), .capture_hit(hit), .capture_reflection(pulses > 3'd1),
        .capture_clear(clear), .capture_accept(accept), .frame_start(frame_start),
        .frame_done(frame_done), .flags(flags), .start_count(start_count),
        .laser_en(laser_en), .active(active), .active_count(seq_count), .active_step(seq_step),
        .active_rev(active_rev)
    );

    /* verilator lint_off PINCONNECTEMPTY */
    photo_capture #(.COUNTER_WIDTH(32), .TIME_W(16)) cap (
        .clk(clk), .rst(rst), .clear(clear), .accept(accept),
        .pd_rise_next(lit & ~lit_reg), .pd_fall_next(~lit & lit_reg), .count(seq_count),
        .step(seq_step), .since_step(since_step), .shift(1'b0), .shift_in(28'd0),
        .shift_out(), .busy(busy), .hit(hit), .pulses(pulses),
        .rise_count(rise_count), .fall_count(), .rise_dt(), .rise_span(), .fall_dt(),
        .fall_span()
    );
    /* verilator lint_on PINCONNECTEMPTY */
endmodule

`default_nettype wire

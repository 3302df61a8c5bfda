`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for ccpu_top driven by the laser scene model. The clock is generated here, and
// so are the transmitter and receiver signals: Python computes every edge of the scene ahead of
// time (encoders, beam-breaks, and for each laser the pulses its plane would make on each
// photodiode) and writes them to events.txt in the run directory; once `start` rises, this
// wrapper plays them back with delays, without a Python callback per edge. A photodiode sees a
// laser's pulse only while the CCPU has that laser switched on, plus any ambient chatter.
// events.txt lines: "<delay since previous event, ps> <signal index> <level>", signals
//   [0, L) encoder A, [L, 2L) encoder B, [2L, 3L) beam-break,
//   3L + l*P + p  pulse of laser l on photodiode p,   3L + L*P + p  chatter on photodiode p.
module tb_ccpu_top #(
    parameter integer LASERS = 3,
    parameter integer PHOTOS = 4,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 4_000_000,
    parameter integer X2_XOR = 0,
    parameter integer COUNTS_PER_REV = 20504,
    parameter integer STATUS_PERIOD_US = 10_000,
    parameter integer DEFAULT_TIMEOUT_US = 25_000,
    parameter integer DEFAULT_GLITCH = 4
) (
    input  wire              rst,
    input  wire              start,
    input  wire              rxd,
    output wire              txd,
    output wire [LASERS-1:0] laser_en,
    output wire [LASERS-1:0] motor_ok,
    output reg               done,      // every event has been played
    output reg  [31:0]       played,
    output reg               clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    localparam integer NSIG = 3 * LASERS + LASERS * PHOTOS + PHOTOS;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reg [NSIG-1:0] sig = {NSIG{1'b0}};

    integer fd;
    integer n;
    reg [63:0] delay_ps;
    integer index;
    integer level;
    initial begin
        done = 1'b0;
        played = 32'd0;
        wait (start === 1'b1);
        fd = $fopen("events.txt", "r");
        if (fd == 0) begin
            $display("tb_ccpu_top: cannot open events.txt");
            $finish;
        end
        n = $fscanf(fd, "%d %d %d\n", delay_ps, index, level);
        while (n == 3) begin
            #(delay_ps * 0.001);
            sig[index] = level[0];
            played = played + 1;
            n = $fscanf(fd, "%d %d %d\n", delay_ps, index, level);
        end
        $fclose(fd);
        done = 1'b1;
    end

    wire [PHOTOS-1:0] photo;
    genvar l, p;
    generate
        for (p = 0; p < PHOTOS; p = p + 1) begin : receiver
            wire [LASERS-1:0] lit;
            for (l = 0; l < LASERS; l = l + 1) begin : beam_on_photodiode
                assign lit[l] = laser_en[l] & sig[3*LASERS + l*PHOTOS + p];
            end
            assign photo[p] = (|lit) | sig[3*LASERS + LASERS*PHOTOS + p];
        end
    endgenerate

    ccpu_top #(
        .LASERS(LASERS), .PHOTOS(PHOTOS), .COUNTER_WIDTH(COUNTER_WIDTH), .CLK_HZ(CLK_HZ),
        .BAUD(BAUD), .X2_XOR(X2_XOR), .COUNTS_PER_REV(COUNTS_PER_REV),
        .STATUS_PERIOD_US(STATUS_PERIOD_US), .DEFAULT_TIMEOUT_US(DEFAULT_TIMEOUT_US),
        .DEFAULT_GLITCH(DEFAULT_GLITCH)
    ) dut (
        .clk(clk), .rst(rst),
        .enc_a(sig[0 +: LASERS]), .enc_b(sig[LASERS +: LASERS]), .beam(sig[2*LASERS +: LASERS]),
        .laser_en(laser_en), .photo(photo), .rxd(rxd), .txd(txd), .motor_ok(motor_ok)
    );
endmodule

`default_nettype wire

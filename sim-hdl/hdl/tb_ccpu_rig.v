`timescale 1ns / 1ps
`default_nettype none

// Wrapper for the live virtual rig (theodolite_hdl.rig_bench): ccpu_top with the laser scene
// played from a stream of event files, for as long as the rig runs. Python writes the scene's
// edges a chunk at a time ("events-<n>.txt" in the run directory, the format of tb_ccpu_top's
// events.txt, each delay counted from the previous event even across files); this wrapper
// plays chunk n, then opens chunk n + 1, and `chunk` tells Python which one it is playing, so
// the next is written (with the receiver where it is now) long before it is needed.
// The CCPU's txd is decoded here into bytes (`tx_byte`, `tx_count` steps once per byte): one
// Python callback per byte instead of one per bit. The host's bytes come in on rxd.
//   signals [0, L) encoder A, [L, 2L) encoder B, [2L, 3L) beam-break,
//   3L + l*P + p  pulse of laser l on photodiode p,   3L + L*P + p  chatter on photodiode p.
module tb_ccpu_rig #(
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
    output reg  [31:0]       chunk,        // the event file being played
    output reg  [7:0]        tx_byte,      // the CCPU's last byte
    output reg  [31:0]       tx_count,     // bytes the CCPU has sent
    output reg  [31:0]       tx_framing,   // bytes whose stop bit was low
    output reg               clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    localparam real BIT_NS = 1_000_000_000.0 / BAUD;
    localparam integer NSIG = 3 * LASERS + LASERS * PHOTOS + PHOTOS;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reg [NSIG-1:0] sig = {NSIG{1'b0}};

    integer fd;
    integer n;
    reg [63:0] delay_ps;
    integer index;
    integer level;
    reg [8*32-1:0] name;
    initial begin
        chunk = 32'd0;
        wait (start === 1'b1);
        forever begin
            $sformat(name, "events-%0d.txt", chunk);
            fd = $fopen(name, "r");
            if (fd == 0) begin
                $display("tb_ccpu_rig: cannot open events-%0d.txt", chunk);
                $finish;
            end
            n = $fscanf(fd, "%d %d %d\n", delay_ps, index, level);
            while (n == 3) begin
                #(delay_ps * 0.001);
                sig[index] = level[0];
                n = $fscanf(fd, "%d %d %d\n", delay_ps, index, level);
            end
            $fclose(fd);
            chunk = chunk + 32'd1;
        end
    end

    // 8N1 receiver for the CCPU's txd, sampling each bit in its middle like a PC's UART
    reg [7:0] shift;
    integer b;
    initial begin
        tx_byte = 8'd0;
        tx_count = 32'd0;
        tx_framing = 32'd0;
        wait (start === 1'b1);
        forever begin
            @(negedge txd);
            #(1.5 * BIT_NS);
            for (b = 0; b < 8; b = b + 1) begin
                shift[b] = txd;
                #(BIT_NS);
            end
            if (txd !== 1'b1) tx_framing = tx_framing + 32'd1;
            tx_byte = shift;
            tx_count = tx_count + 32'd1;
        end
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

    wire [LASERS-1:0] motor_ok;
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

`timescale 1ns / 1ps
`default_nettype none

// iCEBreaker (iCE40UP5K-SG48) top: the 12 MHz oscillator through the PLL to 48 MHz (or to
// 24 MHz when built with PLL_24MHZ defined: `make bitstream PLL_MHZ=24`), reset
// held until the PLL locks (and while BTN_N is pressed), the CCPU on the PMOD pins (pin map in
// icebreaker.pcf) and the FTDI UART.
module icebreaker_top (
    input  wire       CLK,       // 12 MHz
    input  wire       BTN_N,
    input  wire       RX,        // from the FTDI
    output wire       TX,        // to the FTDI
    input  wire [2:0] ENC_A,
    input  wire [2:0] ENC_B,
    input  wire [2:0] BEAM,
    input  wire [3:0] PHOTO,
    output wire [2:0] LASER_EN,
    output wire       LEDR_N,    // a motor is stalled or not yet zeroed
    output wire       LEDG_N     // every motor ok
);

    wire clk_48;
    wire locked;

`ifdef PLL_24MHZ
    localparam integer CLK_HZ = 24_000_000;
    localparam [2:0] DIVQ = 3'b101;  // 12 MHz * 64 / 32 = 24 MHz (icepll -i 12 -o 24)
`else
    localparam integer CLK_HZ = 48_000_000;
    localparam [2:0] DIVQ = 3'b100;  // 12 MHz * 64 / 16 = 48 MHz (icepll -i 12 -o 48)
`endif

    SB_PLL40_PAD #(
        .FEEDBACK_PATH("SIMPLE"),
        .DIVR(4'b0000),
        .DIVF(7'b0111111),
        .DIVQ(DIVQ),
        .FILTER_RANGE(3'b001)
    ) pll (
        .PACKAGEPIN(CLK),
        .PLLOUTGLOBAL(clk_48),
        .LOCK(locked),
        .RESETB(1'b1),
        .BYPASS(1'b0)
    );

    reg [3:0] rst_sync_reg = 4'hF;
    always @(posedge clk_48) rst_sync_reg <= {rst_sync_reg[2:0], ~locked | ~BTN_N};
    wire rst = rst_sync_reg[3];

    wire [2:0] motor_ok;

    ccpu_top #(
        .LASERS(3), .PHOTOS(4), .COUNTER_WIDTH(32), .CLK_HZ(CLK_HZ), .BAUD(1_000_000)
    ) ccpu (
        .clk(clk_48), .rst(rst),
        .enc_a(ENC_A), .enc_b(ENC_B), .beam(BEAM), .laser_en(LASER_EN), .photo(PHOTO),
        .rxd(RX), .txd(TX), .motor_ok(motor_ok)
    );

    assign LEDG_N = ~(&motor_ok);
    assign LEDR_N = &motor_ok;

endmodule

`default_nettype wire

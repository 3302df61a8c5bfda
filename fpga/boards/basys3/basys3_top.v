`timescale 1ns / 1ps
`default_nettype none

// Basys 3 (Artix-7 XC7A35T) top: the CCPU straight on the 100 MHz oscillator, BTNC as reset,
// the USB-UART bridge, PMOD JA/JB for the transmitter and receiver signals (basys3.xdc).
module basys3_top (
    input  wire        clk,       // 100 MHz
    input  wire        btnC,
    input  wire        RsRx,
    output wire        RsTx,
    input  wire [2:0]  enc_a,
    input  wire [2:0]  enc_b,
    input  wire [2:0]  beam,
    input  wire [3:0]  photo,
    output wire [2:0]  laser_en,
    output wire [2:0]  led       // motor ok, one per motor
);

    reg [3:0] rst_sync_reg = 4'hF;
    always @(posedge clk) rst_sync_reg <= {rst_sync_reg[2:0], btnC};

    ccpu_top #(
        .LASERS(3), .PHOTOS(4), .COUNTER_WIDTH(32), .CLK_HZ(100_000_000), .BAUD(1_000_000)
    ) ccpu (
        .clk(clk), .rst(rst_sync_reg[3]),
        .enc_a(enc_a), .enc_b(enc_b), .beam(beam), .laser_en(laser_en), .photo(photo),
        .rxd(RsRx), .txd(RsTx), .motor_ok(led)
    );

endmodule

`default_nettype wire

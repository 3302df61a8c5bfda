`timescale 1ns / 1ps
`default_nettype none

// Clocks since the active motor's last encoder step (1 on the clock after a step), saturating
// at all ones: the photodiode captures time their edges against it for interpolation.
module step_timer #(
    parameter integer TIME_W = 12
) (
    input  wire              clk,
    input  wire              step,
    output wire [TIME_W-1:0] since_step
);

    reg [TIME_W-1:0] since_reg = {TIME_W{1'b0}};
    reg              full_reg = 1'b0;  // since_reg is all ones: it stays there
    always @(posedge clk) begin
        if (step) since_reg <= {{(TIME_W-1){1'b0}}, 1'b1};
        else if (!full_reg) since_reg <= since_reg + 1'b1;
        full_reg <= !step && (full_reg || since_reg == {{(TIME_W-1){1'b1}}, 1'b0});
    end
    assign since_step = since_reg;

endmodule

`default_nettype wire

// `ballbot sitl --balance pid|lqr`: arm and hold a minute in BALANCE (the double loop) or in
// LQR (`args.lqr`; it needs a model). Run as a file, it balances in BALANCE.

let lqr = if "lqr" in args { args.lqr } else { false };
wait(0.2);
arm();
if lqr {
    mode("LQR");
}
hold(60);

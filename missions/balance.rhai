// `ballbot sitl --balance pid|lqr`: arm and hold a minute in BALANCE (the double loop) or in
// LQR (`args.lqr`; it needs a model).

wait(0.2);
arm();
if args.lqr {
    mode("LQR");
}
hold(60);

// A 1 m square at 0.1 m/s from where the ball stands, dwelling 2 s at each corner. Identifies
// both planes first unless their models are known (`--params` with MDL_USE = 1).

wait(0.2);
arm();
if !has_model("x") || !has_model("y") {
    wait(1.8);
    use_model(identify(excite(#{ plane: "both" })));
}
mode("LQR");
wait(2.0);
let here = state();
let x = here.x.position;
let y = here.y.position;
path([[x + 1.0, y], [x + 1.0, y + 1.0], [x, y + 1.0], [x, y]], #{ speed: 0.1, dwell: 2.0 });
hold(10);

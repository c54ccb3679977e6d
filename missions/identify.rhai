// `ballbot sitl --identify PLANE`: balance, excite the plane (`args.plane`: "x", "y" or
// "both"; y when run as a file), identify, switch to LQR if the model is accepted, and hold 30 s.

let plane = if "plane" in args { args.plane } else { "y" };
wait(0.2);
arm();
wait(1.8);
let model = identify(excite(#{ plane: plane }));
if model.accepted {
    use_model(model);
    mode("LQR");
} else {
    log(`model refused: ${model.reason}`);
}
hold(30);

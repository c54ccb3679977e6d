// A loop and a condition: identify y, and while the tilt fit is below 90 % excite again with
// a 1.5 times larger multisine, three tries at most. Then LQR and a 10 cm step.

wait(0.2);
arm();
wait(1.8);
let alpha = param("ID_ALPHA");
let model = ();
for attempt in 1..=3 {
    model = identify(excite(#{ plane: "y", alpha: alpha }));
    let good = model.accepted && model.y.fit.tilt >= 90.0;
    log(`attempt ${attempt} at alpha ${alpha}: ${model}`);
    if good {
        break;
    }
    alpha *= 1.5;
}
if !model.accepted {
    throw `no acceptable model of y after three tries: ${model.reason}`;
}
use_model(model);
mode("LQR");
wait(2.0);
smooth_step(#{ axis: "y", distance: 0.1 });
hold(10);

// The paper's pipeline, end to end: balance with the hand-tuned double loop, excite y with the
// multisine, identify the 8-parameter model from the closed loop, design the LQR on it, then
// the MPC's 20 cm smooth step in y, and hold. `ballbot sitl` runs this mission when given no
// other; a plane whose model is known already (`--params` with MDL_USE = 1) is not identified
// again.

wait(0.2);                  // the hand holds the body still a moment
arm();                      // BALANCE: state feedback and PID on the ball speed

if !has_model("y") {
    wait(1.8);
    // ID_LEAD_S of excitation, then ID_PERIODS periods of the multisine (100 s each).
    let recording = excite(#{ plane: "y" });
    let model = identify(recording);
    log(`y: ${model}`);
    use_model(model);       // refused (a script error) unless every plane was accepted
}

mode("LQR");
wait(2.0);
smooth_step(#{ axis: "y", distance: 0.2, duration: 3.0 });  // TRACK holds 1 s, then steps
hold(20);

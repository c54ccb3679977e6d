// `ballbot sitl --track SPEC`: identify the planes the path needs that have no model yet,
// switch to LQR, follow the path (`args.track`, in the command line's form) and hold
// `args.hold` seconds. Run as a file, it follows the paper's 20 cm step in y.

let spec = if "track" in args { args.track } else { "smooth-step:y:0.2" };
let planes = if "planes" in args { args.planes } else { ["y"] };
let settle = if "hold" in args { args.hold } else { 20.0 };
let missing = planes.filter(|plane| !has_model(plane));
wait(0.2);
arm();
if missing.len() > 0 {
    wait(1.8);
    let plane = if missing.len() == 2 { "both" } else { missing[0] };
    use_model(identify(excite(#{ plane: plane })));
}
mode("LQR");
wait(2.0);
track(spec);
hold(settle);

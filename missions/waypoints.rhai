// Irregular waypoints in the local frame: a goto, then a path through points read from a
// list, with a log line at each leg.

wait(0.2);
arm();
if !has_model("x") || !has_model("y") {
    wait(1.8);
    use_model(identify(excite(#{ plane: "both" })));
}
mode("LQR");
wait(2.0);
let start = state();
go_to(start.x.position + 0.3, start.y.position, 0.1);
let legs = [[0.5, 0.2], [0.2, 0.5], [-0.1, 0.1]];
for leg in legs {
    let p = [start.x.position + leg[0], start.y.position + leg[1]];
    log(`to ${p}`);
    path([p], #{ speed: 0.08, dwell: 1.0 });
}
hold(5);

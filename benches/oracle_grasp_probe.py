import sys, numpy as np, time
from genhoi.pipeline import RunConfig, build_scene, track
from genhoi.scene import build_model
from genhoi.robot import Robot
from genhoi.metrics import evaluate
from genhoi.optimize import solve_terminal, smooth_tail, TerminalParams
from genhoi.trajectory import Trajectory
from genhoi.sources.sim_demonstrator import demonstrate
robot = Robot.g1()
delta = float(sys.argv[3]) if len(sys.argv) > 3 else 0.06
for name in sys.argv[1].split(","):
    for d in [float(x) for x in sys.argv[2].split(",")]:
        cfg = RunConfig(object_name=name, distance=d, render_rollout=False)
        scene = build_scene(cfg); model = build_model(scene)
        demo = demonstrate(scene, 5.0, 30.0, 0, robot, model=model)
        N = demo.contact_frame; q = demo.trajectory.qpos
        targets = robot.hand_poses(q[N]).copy(); targets[:, :3, 3] = demo.contact_points
        res = solve_terminal(robot, q[N], targets, TerminalParams(inward_bias=delta))
        opt = Trajectory(smooth_tail(q, N, res.qpos, 90, robot=robot, params=TerminalParams(inward_bias=delta)), 30.0)
        ro, _ = track(scene, opt, cfg, model)
        ev = evaluate(ro, demo.contact_points, demo.contact_time)
        print(f"{name} d={d} δ={delta}: success={ev.success} lift={ev.lift_duration_s:.2f}s max={ev.max_lift_height_m:.3f} err={ev.hand_contact_error_m:.3f} reach={res.reach.value} poserr={res.position_errors.round(3)} fell={ev.fell} contact={ro.hand_object_contact[::70].astype(int).tolist()}", flush=True)
if len(sys.argv) > 4:
    r = ro
    for i in range(250, len(r.times), 25):
        hp = r.hand_positions[i]; rh = robot.hand_poses(r.reference_qpos[i])[:, :3, 3]
        print(f"t={r.times[i]:.2f} obj={r.object_pose[i,:3].round(3)} hands={hp.round(3).tolist()} sep={np.linalg.norm(hp[0]-hp[1]):.3f} refsep={np.linalg.norm(rh[0]-rh[1]):.3f} ref={rh.round(3).tolist()} F={r.hand_object_force[i].round(1)}")

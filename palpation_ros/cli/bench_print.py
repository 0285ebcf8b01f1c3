"""``palpation bench``'s tables: one printer per target (``PRINTERS``), of the result ``--json`` prints whole."""
from __future__ import annotations


def _print_link(result: dict) -> None:
    print(f"teleop graph split over two emulated sites, {result['duration_s']:.0f} s per setting")
    print(f"  {'asked':>6} {'loss':>5} {'one-way p50':>12} {'p99':>8} {'drops':>7} {'aligned':>8} {'raw':>7} "
          f"{'max F':>6} {'RTF':>6} {'CPU':>5}")
    for r in result["settings"]:
        w, t = r["one_way_ms"], r["tracking_rms_mm"]
        print(f"  {w['asked']:>4.0f}ms {r['loss_percent']:>4.1f}% {w['p50']:>10.2f}ms {w['p99']:>6.1f}ms "
              f"{r['drop_rate']:>7.2%} {t['aligned']:>6.2f}mm {t['raw']:>5.2f}mm {r['max_contact_force_n']:>5.1f}N "
              f"{r['realtime_factor']:>6.3f} {r['cpu_cores']:>5.2f}")


def _print_paths(result: dict) -> None:
    print(f"path models on {result['demonstrations']} demonstrations ({result['train_demonstrations']} "
          f"trained on, {result['epochs']} epochs, {result['threads']} thread, {result['layout']} layout)")
    print(f"  {'model':<6} {'training (s)':>13} {'rollout of ' + str(result['rollout_points']) + ' points (s)':>28}")
    for name, seconds in result["training_s"].items():
        print(f"  {name:<6} {seconds:>13.1f} {result['rollout_s'][name]:>28.2f}")
    print(f"  {'all':<6} {result['training_total_s']:>13.1f}")


def _print_flat(result: dict) -> None:
    width = max(map(len, result)) + 2
    for key, value in result.items():
        print(f"  {key:<{width}} {value:.4g}" if isinstance(value, float) else f"  {key:<{width}} {value}")


def _print_graph(result: dict) -> None:
    if "with_viewer" in result:  # --view: both runs, then the difference the viewer makes
        for run in ("without_viewer", "with_viewer"):
            _print_graph(result[run])
            print()
        off, on = result["without_viewer"], result["with_viewer"]
        print("the viewer's cost (with - without)")
        print(f"  real-time factor           {off['realtime_factor']:.3f} -> {on['realtime_factor']:.3f}")
        print(f"  drop rate                  {off['drop_rate']:.4%} -> {on['drop_rate']:.4%}")
        print(f"  CPU (share of one core)    {off['cpu_total_share']:.2f} -> {on['cpu_total_share']:.2f}, of which the "
              f"viewer node {on['nodes']['viewer']['cpu_share'] or 0.0:.2f} and its rerun server "
              f"{on['rerun_server_cpu_share'] or 0.0:.2f}")
        return
    if "per_node" in result:  # --process-per-node: a process per node, then a process per site
        for run in ("per_node", "composed"):
            _print_graph(result[run])
            print()
        apart, together = result["per_node"], result["composed"]
        print("a process per node -> each site's nodes in one process")
        print(f"  CPU (share of one core)    {apart['cpu_total_share']:.2f} -> {together['cpu_total_share']:.2f} "
              f"(x {result['cpu_composed_over_per_node']:.2f})")
        print(f"  real-time factor           {apart['realtime_factor']:.3f} -> {together['realtime_factor']:.3f}")
        print(f"  latency p50 / p99          {apart['latency_ms']['p50']} / {apart['latency_ms']['p99']} ms -> "
              f"{together['latency_ms']['p50']} / {together['latency_ms']['p99']} ms")
        return
    print(f"teleop graph over DDS, {result['steady_window_s']:.0f} s steady window, "
          f"{'recorded' if result['recorded'] else 'not recorded'}, {'with' if result['viewer'] else 'without'} the viewer"
          + (", each site's nodes in one process" if result["composed"] else ""))
    latency, since_start = result["latency_ms"], result["latency_since_start_ms"]
    print(f"  leader → follower latency  p50 {latency['p50']} ms, p99 {latency['p99']} ms, p99.9 {latency['p99_9']} ms "
          f"({latency['messages']} messages; since start p99 {since_start['p99']} ms)")
    if latency["over_2ms_share"] is not None:
        print(f"  messages later than 2 ms   {latency['over_2ms_share']:.3%}")
    print(f"  drop rate                  {result['drop_rate']:.4%}")
    print(f"  real-time factor           {result['realtime_factor']:.3f}")
    print(f"  CPU (share of one core)    {result['cpu_total_share']:.2f} in all")
    stalls = result["host_stalls"]
    print(f"  host stalls, idle, {stalls['seconds']:.0f} s     {stalls['lost_share']:.2%} of the time lost; "
          f"{stalls['stalls_over_2ms']} stalls > 2 ms, {stalls['stalls_over_10ms']} > 10 ms, longest {stalls['max_ms']:.1f} ms")
    bare = result["bare_rclpy_pair_latency_ms"]
    print(f"  bare rclpy pair, idle      p50 {bare['p50']:.2f} ms, p99 {bare['p99']:.2f} ms, "
          f"{bare['over_2ms_share']:.2%} later than 2 ms ({bare['messages']} messages, no graph running)")
    if result["latency_p99_over_floor"] is not None:
        print(f"  graph p99 / bare pair p99  {result['latency_p99_over_floor']:.2f}")
    for name, node in result["nodes"].items():
        rate = "-" if node["rate_hz"] is None else f"{node['rate_hz']:.1f} Hz ({node['rate_of']})"
        share = "-" if node["cpu_share"] is None else f"{node['cpu_share']:.2f}"
        print(f"    {name:<16} {rate:<44} CPU {share}")
    for name, share in result["cpu_per_process"].items():
        if "+" in name:
            print(f"    process {name}: CPU {share:.2f}")


def _print_sim(result: dict) -> None:
    print(f"lockstep rig on {result['phantom']}, {result['simulated_s']:.0f} simulated s on CPU {result['cpu']}, "
          f"in contact {100 * result['contact_share']:.0f} % of the time")
    print(f"  real-time factor   {result['realtime_factor']:.2f}")
    print(f"  step               {result['step_us']:.1f} µs")
    for part, us in result["part_step_us"].items():
        print(f"    {part:<16} {us:.1f} µs")


def _print_messages(result: dict) -> None:
    print(f"one {result['rate_hz']:.0f} Hz JointState stream between two processes, CPU share of one core "
          f"over {result['seconds']:.0f} s each")
    for key, value in result.items():
        if isinstance(value, float) and key not in ("seconds", "rate_hz"):
            print(f"  {key:<28} {value:.3f}")
    for key in ("receive_us_per_message", "publish_us_per_message"):
        print(f"  {key}: " + ", ".join(f"{way} {us:.0f}" for way, us in result[key].items()))


def _print_examine(result: dict) -> None:
    from palpation_ros.examiner.bench import format_table

    print(format_table(result))


PRINTERS = {"paths": _print_paths, "explore": _print_flat, "heart": _print_flat, "graph": _print_graph,
            "sim": _print_sim, "messages": _print_messages, "link": _print_link, "examine": _print_examine}

//! One sample on one and on two threads, alternated in one process, at N = 5600, 22400 and 89600 (the
//! N = 1400 state at `P* = 1` of `benches/data/rr-p1.json.gz` tiled 2x2, 4x4, 8x8 and renumbered in
//! the spatial order, as runs number their disks):
//! - `force loop`: one evaluation; `rebuild`: one Verlet-list rebuild, history carried over;
//! - `20 steps`: `STEP_BATCH` whole steps under the barostat at the state's pressure (no rebuild);
//! - `ramp, 1000 steps`: the first 1000 steps of the ramp's next increment (`P* = 1 -> 1.33`), the
//!   packing collapsing under the new load, its list rebuilt as the rule asks;
//! - `gas, 1000 steps`: 1000 steps of the paper's granular gas (`Phi = 0.36`, `v0 = v*`, drawn as
//!   `cohpack run` draws it and in the spatial order), fixed cell: few contacts, frequent rebuilds,
//!   the aggregation's mix.
//!
//! A shared 2-core machine varies by 10-20 % from one minute to the next, more than criterion's
//! intervals say, so the thread counts are not measured one after the other: each round times every
//! cost once on each thread count, `COHPACK_THREADS_ROUNDS` rounds, and the table gives the fastest
//! and the median call of each, the speed-up of the fastest calls, and the median over the rounds of
//! each round's speed-up (its two calls a few milliseconds apart, so both see the same machine). Each call starts from the same stored state
//! (the set-up, the neighbour list included, is not timed).
//!
//! Run: `cargo bench --bench threads` (`COHPACK_THREADS_MAX_N=22400` skips the largest size;
//! `COHPACK_THREADS_ROUNDS` sets the rounds, default 15; `COHPACK_THREADS_TILES="4x2"` replaces the
//! tilings, default `"2x2 4x4 8x8"`: 4x2 gives N = 11200, the size of the data set's largest sample).
//! Prints a markdown table.

mod common;

use cohpack::commands::bench_scaling::STEP_BATCH;
use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::forces::{compute_forces, ForceState};
use cohpack::model::law::stiffest_frequency;
use cohpack::model::neighbors::NeighborList;
use cohpack::model::threads::with_sample_threads;
use cohpack::model::{LawParams, Load, Packing};
use cohpack::protocol::gas;
use common::load;
use std::time::Instant;

const THREADS: [usize; 2] = [1, 2];

/// Seconds of one call of `cost` on `threads` threads from the state `packing`.
fn time_once(cost: &str, law: LawParams, packing: &Packing, threads: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    let params = DynamicsParams::default();
    match cost {
        "force loop" => {
            let mut p = packing.clone();
            let mut list = NeighborList::new(params.skin);
            list.build(&mut p, &law).expect("the list builds");
            let dt = params.time_step_factor / stiffest_frequency(&law, &p.grains);
            let mut out = ForceState::new(p.len());
            compute_forces(&law, &p, &mut list, dt, &mut out);
            // `compute_forces` takes its threads from the pool it runs in.
            pool.install(|| {
                let t0 = Instant::now();
                compute_forces(&law, &p, &mut list, dt, &mut out);
                t0.elapsed().as_secs_f64()
            })
        }
        "rebuild" => {
            let mut p = packing.clone();
            let mut list = NeighborList::new(params.skin);
            list.build(&mut p, &law).expect("the list builds");
            pool.install(|| {
                let t0 = Instant::now();
                list.rebuild(&mut p, &law).expect("the list rebuilds");
                t0.elapsed().as_secs_f64()
            })
        }
        "steps" | "ramp" | "gas" => {
            let (load, steps) = match cost {
                "steps" => (Load::Isotropic { pressure: 1.0 }, STEP_BATCH),
                "ramp" => (Load::Isotropic { pressure: 1.3335 }, 1000),
                _ => (Load::FixedCell, 1000),
            };
            let mut p = packing.clone();
            // Every loop of the sample (the set-up's list and forces, the steps, the rebuilds) on
            // `threads` threads.
            with_sample_threads(threads, || {
                let mut it = Integrator::new(law, params, &mut p).expect("the integrator starts");
                let t0 = Instant::now();
                it.run(&mut p, &load, 0.0, steps).expect("the state steps");
                t0.elapsed().as_secs_f64()
            })
        }
        _ => unreachable!("no cost {cost}"),
    }
}

fn main() {
    // `cargo bench` passes `--bench`; this harness takes no arguments.
    let Some(base) = load("rr-p1.json.gz") else {
        return;
    };
    let max_n: usize = std::env::var("COHPACK_THREADS_MAX_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(usize::MAX);
    let rounds: usize = std::env::var("COHPACK_THREADS_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let tiles = tilings(
        &std::env::var("COHPACK_THREADS_TILES").unwrap_or_else(|_| "2x2 4x4 8x8".to_string()),
    );
    let law = LawParams::paper(0.005);
    println!(
        "| cost | N | 1 thread, fastest (median) | 2 threads, fastest (median) | speed-up, fastest | speed-up, median of rounds |"
    );
    println!("|---|---|---|---|---|---|");
    for (tx, ty) in tiles {
        let packing = base.tiled(tx, ty).spatially_ordered();
        let n = packing.len();
        if n > max_n {
            continue;
        }
        let mut rng = rand_pcg::Pcg64::new(1, 0);
        let v0 = gas::escape_velocity(&law);
        let gas = gas::granular_gas(n, 0.36, v0, law.range(), &mut rng)
            .expect("the gas is drawn")
            .spatially_ordered();
        for cost in ["force loop", "rebuild", "steps", "ramp", "gas"] {
            let state = if cost == "gas" { &gas } else { &packing };
            // The long costs get a third of the rounds.
            let rounds = if matches!(cost, "ramp" | "gas") {
                rounds.div_ceil(3)
            } else {
                rounds
            };
            let mut times = vec![Vec::new(); THREADS.len()];
            for _ in 0..rounds {
                for (k, &threads) in THREADS.iter().enumerate() {
                    times[k].push(time_once(cost, law, state, threads));
                }
            }
            let mut ratios: Vec<f64> = times[0].iter().zip(&times[1]).map(|(a, b)| a / b).collect();
            ratios.sort_by(f64::total_cmp);
            let stats: Vec<(f64, f64)> = times
                .iter_mut()
                .map(|t| {
                    t.sort_by(f64::total_cmp);
                    (t[0], t[t.len() / 2])
                })
                .collect();
            let cell = |(fastest, median): (f64, f64)| {
                format!("{} ({})", milliseconds(fastest), milliseconds(median))
            };
            let label = match cost {
                "steps" => format!("{STEP_BATCH} steps"),
                "ramp" | "gas" => format!("{cost}, 1000 steps"),
                _ => cost.to_string(),
            };
            println!(
                "| {label} | {n} | {} | {} | {:.2} | {:.2} |",
                cell(stats[0]),
                cell(stats[1]),
                stats[0].0 / stats[1].0,
                ratios[ratios.len() / 2]
            );
        }
    }
}

/// `"AxB CxD ..."`: the tilings of the stored state, `A` copies along x and `B` along y each.
fn tilings(list: &str) -> Vec<(usize, usize)> {
    list.split_whitespace()
        .map(|t| {
            let parse =
                |s: Option<&str>| s.and_then(|s| s.parse::<usize>().ok()).filter(|&k| k > 0);
            let mut counts = t.split('x');
            match (parse(counts.next()), parse(counts.next()), counts.next()) {
                (Some(a), Some(b), None) => (a, b),
                _ => panic!(
                    "COHPACK_THREADS_TILES: `{t}` is not a tiling AxB of two positive counts"
                ),
            }
        })
        .collect()
}

fn milliseconds(seconds: f64) -> String {
    format!("{:.3} ms", seconds * 1e3)
}

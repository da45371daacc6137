//! Growing the tree: branches continued generation by generation from
//! their tasks (in parallel), the bifurcation points on each, the
//! daughters they seed, up to the generation and branch limits.

use super::dedup::*;
use super::ends::end_on_bifurcation_points;
use super::images::*;
use super::seeding::*;
use super::*;

pub(super) fn run_task(
    model: &Model,
    task: &Task,
    settings: &Settings,
    options: &AtlasOptions,
    observer: &dyn Observer,
) -> TaskResult {
    let trace = continue_branch(
        model,
        task.subspace,
        task.start,
        &task.direction,
        task.parent_subspace,
        settings,
        observer,
    );
    let mut points = Vec::new();
    if trace.stop != StopReason::Cancelled {
        let joined = matches!(trace.stop, StopReason::JoinedParent(_));
        // Only the breakings into followed subspaces are located.
        let breakings: Vec<Breaking> = Breaking::candidates(task.subspace)
            .into_iter()
            .filter(|b| options.follows(b.into))
            .collect();
        for located in bifurcation::scan_among(model, task.subspace, &trace.points, &breakings, joined, 1e-8, &|| {
            observer.cancelled()
        }) {
            let speed = located.orbit.speed();
            if speed < settings.min_speed || speed > settings.max_speed {
                continue;
            }
            let daughter = bifurcation::branching_direction(model, &located).and_then(|d| {
                // Both signs for a transcritical point (two different
                // gaits); one for a pitchfork (the other is its mirror).
                let first = bifurcation::first_daughter_orbit(
                    model,
                    located.breaking,
                    &located.orbit,
                    &d,
                    &bifurcation::DAUGHTER_STEPS,
                )?;
                Some((first, d))
            });
            points.push((located, daughter));
        }
    }
    TaskResult { trace, points }
}

/// Runs tasks on `threads` workers; results come back in task order.
pub(super) fn run_parallel(
    model: &Model,
    tasks: &[Task],
    settings: &Settings,
    options: &AtlasOptions,
    observer: &dyn Observer,
) -> Vec<TaskResult> {
    parallel_map(tasks, options.threads, |task| {
        run_task(model, task, settings, options, observer)
    })
}

/// The paper's letter for a bifurcation from a branch of gait `on` into
/// subspace `into` (MODEL.md §4 table), used to label matching points.
pub(super) fn paper_label(on: Gait, into: Subspace) -> Option<&'static str> {
    match (on, into) {
        (Gait::PF, Subspace::Bounding) => Some("A"),
        (Gait::BG, Subspace::FrontSync) => Some("B"),
        (Gait::BE, Subspace::FrontSync) => Some("C"),
        (Gait::BG, Subspace::HindSync) => Some("D"),
        (Gait::BE, Subspace::HindSync) => Some("E"),
        (Gait::FG, Subspace::Full) => Some("F"),
        (Gait::HE, Subspace::Full) => Some("G"),
        _ => None,
    }
}

/// The gaits along a branch, in the order they first appear.
pub(super) fn gaits_along(orbits: &[BranchOrbit]) -> Vec<Gait> {
    let mut out: Vec<Gait> = Vec::new();
    for o in orbits {
        if !out.contains(&o.gait) {
            out.push(o.gait);
        }
    }
    out
}

/// The branch a task walked, its orbits described on `threads` workers.
pub(super) fn branch_from(
    model: &Model,
    id: usize,
    task: &Task,
    trace: &Trace,
    mirror_of: Option<usize>,
    threads: usize,
) -> Branch {
    let origin = task.origin.and_then(|o| describe(model, &o).ok());
    let described = parallel_map(&trace.points, threads, |p| describe_with(&p.orbit, &p.linearization));
    let orbits: Vec<BranchOrbit> = origin.into_iter().chain(described).collect();
    finish_branch(
        id,
        task.subspace,
        task.parent_branch,
        task.from_bifurcation,
        mirror_of,
        trace.stop.clone(),
        orbits,
    )
}

pub(super) fn finish_branch(
    id: usize,
    subspace: Subspace,
    parent: Option<usize>,
    from_bifurcation: Option<usize>,
    mirror_of: Option<usize>,
    stop_reason: StopReason,
    orbits: Vec<BranchOrbit>,
) -> Branch {
    let speed_min = orbits.iter().map(|o| o.speed).fold(f64::INFINITY, f64::min);
    let speed_max = orbits.iter().map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max);
    let gaits = gaits_along(&orbits);
    // A daughter's first orbit is its bifurcation point, of the parent's
    // gait; it is born as the gait of the next one.
    let born = if from_bifurcation.is_some() { 1 } else { 0 };
    let gait = orbits.get(born).or(orbits.first()).map(|o| o.gait).unwrap_or(Gait::PF);
    let gaits = if from_bifurcation.is_some() && orbits.len() > 1 {
        gaits_along(&orbits[1..])
    } else {
        gaits
    };
    Branch {
        id,
        gait,
        gaits,
        subspace,
        parent,
        from_bifurcation,
        mirror_of,
        permutation: None,
        speed_min,
        speed_max,
        stop_reason,
        orbits,
    }
}

pub(super) fn build(
    model: &Model,
    options: &AtlasOptions,
    observer: &dyn Observer,
    anchor: Option<&Atlas>,
) -> Result<Atlas, AtlasError> {
    let settings = Settings {
        min_speed: options.min_speed,
        max_speed: options.max_speed,
        ..Settings::default()
    };
    // Seeded by homotopy, the first half of the progress is the centred
    // model's atlas and the carrying, the second this model's tree.
    let tree_stage = Stage {
        whole: observer,
        span: (0.5, 1.0),
        prefix: "",
    };
    let (tasks, seeding, tree_observer): (_, _, &dyn Observer) = if crate::seed::has_vertical_hop(model) {
        (
            vertical_hop_tasks(model, &settings, observer)?,
            Seeding::default(),
            observer,
        )
    } else if let Some(anchor) = anchor {
        let (tasks, seeding) = homotopy_tasks(model, anchor, options, &settings, observer)?;
        (tasks, seeding, &tree_stage)
    } else {
        return Err(AtlasError::NoSeed(format!(
            "the model {:?} has no in-place hop to start from",
            model.params
        )));
    };
    let (mut atlas, roots) = grow_tree(model, options, &settings, tree_observer, tasks)?;
    atlas.seeding = seeding;
    // Root task groups are sample indices + 1.
    for (group, outcome) in roots {
        let Some(sample) = atlas.seeding.samples.get_mut(group - 1) else {
            continue;
        };
        match (&mut sample.outcome, outcome) {
            (CarryOutcome::Arrived { branches, .. }, RootOutcome::Branch(id)) => branches.push(id),
            (o @ CarryOutcome::Arrived { .. }, RootOutcome::Duplicate(id)) => {
                if matches!(o, CarryOutcome::Arrived { branches, .. } if branches.is_empty()) {
                    *o = CarryOutcome::OnBranch { branch: id };
                }
            }
            _ => {}
        }
    }
    for sample in &mut atlas.seeding.samples {
        if matches!(&sample.outcome, CarryOutcome::Arrived { branches, .. } if branches.is_empty()) {
            sample.outcome = CarryOutcome::NotFollowed;
        }
    }
    Ok(atlas)
}

/// Maps `f` over `items` on `threads` workers, keeping the order.
pub(super) fn parallel_map<T: Sync, R: Send, F: Fn(&T) -> R + Sync>(items: &[T], threads: usize, f: F) -> Vec<R> {
    // One worker or one item: on this thread, without spawning one.
    if threads <= 1 || items.len() <= 1 {
        return items.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(items.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                results.lock().expect("no panics while holding the lock")[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .expect("threads joined")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// Grows the tree from the root tasks: each generation's branches run in
/// parallel, are scanned for bifurcation points, and spawn the next.
pub(super) fn grow_tree(
    model: &Model,
    options: &AtlasOptions,
    settings: &Settings,
    observer: &dyn Observer,
    mut tasks: Vec<Task>,
) -> Result<(Atlas, Vec<(usize, RootOutcome)>), AtlasError> {
    let settings = settings.clone();
    let mut roots: Vec<(usize, RootOutcome)> = Vec::new();
    let mut branches: Vec<Branch> = Vec::new();
    let mut bifurcations: Vec<Bifurcation> = Vec::new();
    let mut curves: Vec<Curve> = Vec::new();
    let mut orbit_count = 0;
    for generation in 0..MAX_GENERATIONS {
        if tasks.is_empty() || observer.cancelled() {
            break;
        }
        observer.progress(&Progress {
            fraction: generation as f64 / MAX_GENERATIONS as f64,
            current: format!("generation {} ({} branches)", generation + 1, tasks.len()),
            orbits: orbit_count,
        });
        // The generation runs in waves of `threads` tasks, in task order.
        // Before a wave, tasks that would walk a branch found so far are
        // dropped without running (their bifurcation point is linked to
        // it); after it, each task is checked again, in order, against
        // the branches kept before it in its own wave. Tasks of one
        // generation often walk one branch (several homotopy samples land
        // on it, or two bifurcation points are its two ends: the
        // galloping branch from F reaches G); they are walked once. Every
        // task before a wave is settled, so what is kept, and every link,
        // is what checking all of them in order gives, whatever the wave
        // size.
        let mut queue: std::collections::VecDeque<Task> = std::mem::take(&mut tasks).into();
        let mut next = Vec::new();
        while !queue.is_empty() && branches.len() < MAX_BRANCHES {
            let mut wave = Vec::new();
            while wave.len() < options.threads.max(1) {
                let Some(task) = queue.pop_front() else { break };
                match walked_before(&curves, &task) {
                    Some(existing) => {
                        link_duplicate(&mut bifurcations, &branches, &task, existing);
                        if task.group > 0 {
                            roots.push((task.group, RootOutcome::Duplicate(existing)));
                        }
                    }
                    None => wave.push(task),
                }
            }
            let results = run_parallel(model, &wave, &settings, options, observer);
            if observer.cancelled() {
                return Err(AtlasError::Cancelled);
            }
            for (task, result) in wave.iter().zip(results) {
                if branches.len() >= MAX_BRANCHES {
                    break;
                }
                if let Some(existing) = walked_before(&curves, task) {
                    link_duplicate(&mut bifurcations, &branches, task, existing);
                    if task.group > 0 {
                        roots.push((task.group, RootOutcome::Duplicate(existing)));
                    }
                    continue;
                }
                let id = branches.len();
                if task.group > 0 {
                    roots.push((task.group, RootOutcome::Branch(id)));
                }
                let branch = branch_from(model, id, task, &result.trace, None, options.threads);
                orbit_count += branch.orbits.len();
                let gait = branch.gait;
                curves.push(Curve::of(&branch, task.group));
                branches.push(branch);
                // A pitchfork's second daughter is the mirror image of the
                // first: add it right after the branch it mirrors.
                if let (Some(bif), Some(parent_subspace)) = (task.from_bifurcation, task.parent_subspace) {
                    if let Some(swap) = (Breaking {
                        from: parent_subspace,
                        into: task.subspace,
                    })
                    .mirror()
                    {
                        let mirror_id = branches.len();
                        let mirror = mirror_branch(
                            model,
                            mirror_id,
                            &branches[id],
                            swap,
                            branches[id].parent,
                            Some(bif),
                            options.threads,
                        );
                        orbit_count += mirror.orbits.len();
                        curves.push(Curve::of(&mirror, 0));
                        branches.push(mirror);
                        bifurcations[bif].daughters.push(mirror_id);
                    }
                    bifurcations[bif].daughters.push(id);
                }
                for (located, daughter) in result.points {
                    let bif_id = bifurcations.len();
                    let base = paper_label(gait, located.breaking.into)
                        .map(str::to_string)
                        .unwrap_or_else(|| format!("X{bif_id}"));
                    let repeats = bifurcations
                        .iter()
                        .filter(|b: &&Bifurcation| b.label.starts_with(&base))
                        .count();
                    let label = if repeats == 0 {
                        base
                    } else {
                        format!("{base}{}", repeats + 1)
                    };
                    bifurcations.push(Bifurcation {
                        id: bif_id,
                        label,
                        speed: located.orbit.speed(),
                        on_branch: id,
                        into: located.breaking.into,
                        daughters: Vec::new(),
                        orbit: located.orbit,
                    });
                    let Some((first, direction)) = daughter else { continue };
                    let mut signs = vec![1.0];
                    if located.breaking.mirror().is_none() {
                        signs.push(-1.0);
                    }
                    for sign in signs {
                        let start = if sign > 0.0 {
                            Some(first)
                        } else {
                            bifurcation::first_daughter_orbit(
                                model,
                                located.breaking,
                                &located.orbit,
                                &(-&direction),
                                &bifurcation::DAUGHTER_STEPS,
                            )
                        };
                        if let Some(start) = start {
                            next.push(Task {
                                subspace: located.breaking.into,
                                start,
                                direction: &direction * sign,
                                parent_subspace: Some(located.breaking.from),
                                parent_branch: Some(id),
                                from_bifurcation: Some(bif_id),
                                origin: Some(located.orbit),
                                group: 0,
                            });
                        }
                    }
                }
            }
        }
        tasks = next;
    }
    end_on_bifurcation_points(model, &mut branches, &bifurcations, options.threads);
    add_images(model, &mut branches, options.threads);
    for b in &mut bifurcations {
        b.daughters.sort_unstable();
    }
    observer.progress(&Progress {
        fraction: 1.0,
        current: "done".into(),
        orbits: orbit_count,
    });
    Ok((
        Atlas {
            model: *model,
            window: (options.min_speed, options.max_speed),
            scope: options.scope,
            branches,
            bifurcations,
            seeding: Seeding::default(),
        },
        roots,
    ))
}

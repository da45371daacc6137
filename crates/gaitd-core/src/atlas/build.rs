//! Growing the tree: branches continued from their tasks on a pool of
//! workers, the bifurcation points on each, the daughters they seed
//! (queued as their parent settles), up to the generation and branch
//! limits.

use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::sync::Arc;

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
            let other_side = match (&daughter, located.breaking.mirror()) {
                (Some((_, d)), None) => bifurcation::first_daughter_orbit(
                    model,
                    located.breaking,
                    &located.orbit,
                    &(-d),
                    &bifurcation::DAUGHTER_STEPS,
                ),
                _ => None,
            };
            points.push(FoundPoint {
                located,
                daughter,
                other_side,
            });
        }
    }
    // The walk's orbits, and a pitchfork daughter's mirror image, are
    // described here on the worker rather than when the task is settled
    // (the dispatching thread settles one task at a time). A walk that
    // was stopped is never settled as a branch.
    let (orbits, mirrored) = if trace.stop == StopReason::Cancelled {
        (Vec::new(), None)
    } else {
        let orbits = described_orbits(model, task, &trace);
        let mirrored = mirror_swap(task).map(|swap| mirror_orbits(model, &orbits, swap, 1));
        (orbits, mirrored)
    };
    TaskResult {
        trace,
        orbits,
        mirrored,
        points,
    }
}

/// A task's walk described: its bifurcation point first (for a
/// daughter), then every point of the walk.
fn described_orbits(model: &Model, task: &Task, trace: &Trace) -> Vec<BranchOrbit> {
    let origin = task.origin.and_then(|o| describe(model, &o).ok());
    let described = trace.points.iter().map(|p| describe_with(&p.orbit, &p.linearization));
    origin.into_iter().chain(described).collect()
}

/// The leg swap that maps a pitchfork daughter's branch to the second
/// daughter of its bifurcation point (none for a root or a transcritical
/// point's daughter).
fn mirror_swap(task: &Task) -> Option<Permutation> {
    task.from_bifurcation?;
    Breaking {
        from: task.parent_subspace?,
        into: task.subspace,
    }
    .mirror()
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

/// The branch a task walked, of its described `orbits`.
pub(super) fn branch_from(id: usize, task: &Task, trace: &Trace, orbits: Vec<BranchOrbit>) -> Branch {
    finish_branch(
        id,
        task.subspace,
        task.parent_branch,
        task.from_bifurcation,
        None,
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

/// Grows the tree from the root tasks: branches walked on `threads`
/// workers, scanned for bifurcation points, each settled branch's
/// daughters queued behind the tasks before them.
pub(super) fn grow_tree(
    model: &Model,
    options: &AtlasOptions,
    settings: &Settings,
    observer: &dyn Observer,
    roots: Vec<Task>,
) -> Result<(Atlas, Vec<(usize, RootOutcome)>), AtlasError> {
    let settings = settings.clone();
    let mut tree = Tree::default();
    // One queue for the whole tree: the root tasks (generation 0), then the
    // daughters of each branch as it settles, generation by generation
    // (a generation's tasks are all queued once the one before has
    // settled). Tasks run on `threads` workers as each frees up (which one
    // next: `next_to_run`), and are settled in queue order: a task whose
    // start lies on a branch settled so far is not run (its bifurcation
    // point is linked to that branch when its turn comes), and a running
    // task whose start comes to lie on a newly settled branch is stopped
    // (it would be dropped at its turn). At its turn each task is checked
    // against the branches kept before it, in order. Tasks often walk one
    // branch (several homotopy samples land on it, or two bifurcation
    // points are its two ends: the galloping branch from F reaches G);
    // they are walked once. What is kept, and every link, is what checking
    // all of them in order gives, whatever the threads, the order they run
    // in and however long each walk takes. No worker waits for the longest
    // walk of a batch, nor for the rest of a generation: a daughter runs as
    // soon as its parent has settled and a worker is free (the waves of
    // `threads` tasks, and then the generation-by-generation queues, that
    // this replaces left a thread idle for up to 0.45 s).
    let mut queue: Vec<Entry> = roots.into_iter().map(|task| Entry::new(task, 0)).collect();
    let stop_all = |queue: &[Entry]| {
        for entry in queue {
            entry.stop.store(true, Ordering::Relaxed);
        }
    };
    let (job_tx, job_rx) = mpsc::channel::<(usize, Task, Arc<AtomicBool>)>();
    let job_rx = Mutex::new(job_rx);
    let (done_tx, done_rx) = mpsc::channel::<(usize, std::thread::Result<TaskResult>)>();
    std::thread::scope(|scope| {
        let workers = options.threads.max(1);
        for _ in 0..workers {
            let (job_rx, done_tx, settings) = (&job_rx, done_tx.clone(), &settings);
            scope.spawn(move || loop {
                let job = job_rx.lock().map_err(|_| ()).and_then(|rx| rx.recv().map_err(|_| ()));
                let Ok((i, task, stop)) = job else { break };
                let own = Stoppable {
                    whole: observer,
                    stop: &stop,
                };
                // A panic comes back as the task's result, so that the
                // dispatch loop never waits for a worker that is gone.
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    run_task(model, &task, settings, options, &own)
                }));
                if done_tx.send((i, result)).is_err() {
                    break;
                }
            });
        }
        drop(done_tx);
        let (mut settled, mut running, mut full) = (0, 0, false);
        let mut reported: Option<usize> = None;
        // Each round settles what it can (queueing daughters), stops the
        // walks that became duplicates, hands tasks to the free workers, and
        // waits for one to finish.
        while !observer.cancelled() {
            while settled < queue.len() && !full {
                let generation = queue[settled].generation;
                if reported != Some(generation) {
                    reported = Some(generation);
                    let count = queue.iter().filter(|e| e.generation == generation).count();
                    observer.progress(&Progress {
                        fraction: generation as f64 / MAX_GENERATIONS as f64,
                        current: format!("generation {} ({count} branches)", generation + 1),
                        orbits: tree.orbit_count,
                    });
                }
                let entry = &mut queue[settled];
                let result = match std::mem::replace(&mut entry.slot, Slot::Settled) {
                    Slot::Done(r) => Some(r),
                    Slot::Waiting if walked_before(&tree.curves, &entry.task).is_some() => None,
                    other => {
                        entry.slot = other;
                        break;
                    }
                };
                let index = settled;
                settled += 1;
                if tree.branches.len() >= MAX_BRANCHES {
                    full = true;
                    break;
                }
                if let Some(existing) = walked_before(&tree.curves, &queue[index].task) {
                    tree.settle_duplicate(&queue[index].task, existing);
                    continue;
                }
                // Not walked before at its settlement: it ran (a waiting
                // task settles only as a duplicate).
                let Some(result) = result else { continue };
                if let Some(existing) = loop_walked_before(&tree.curves, &queue[index].task, &result.trace) {
                    tree.settle_duplicate(&queue[index].task, existing);
                    continue;
                }
                let daughters = tree.settle_branch(model, options, &queue[index].task, result);
                let generation = queue[index].generation + 1;
                if generation < MAX_GENERATIONS {
                    queue.extend(daughters.into_iter().map(|d| Entry::new(d, generation)));
                }
            }
            if settled == queue.len() || full {
                break;
            }
            // Stop the running walks of branches settled meanwhile.
            for entry in &queue[settled..] {
                if matches!(entry.slot, Slot::Running) && walked_before(&tree.curves, &entry.task).is_some() {
                    entry.stop.store(true, Ordering::Relaxed);
                }
            }
            while running < workers {
                let Some(j) = next_to_run(&queue, &tree.curves, settled) else {
                    break;
                };
                // The workers outlive the dispatch loop, so the channel is
                // open.
                let _ = job_tx.send((j, queue[j].task.clone(), queue[j].stop.clone()));
                queue[j].slot = Slot::Running;
                running += 1;
            }
            // The next task to settle is running now: settling stopped at a
            // task not done, which is running or, waiting and not walked
            // before, is the one `next_to_run` hands out first.
            debug_assert!(running > 0, "a task to settle, none running");
            if running == 0 {
                break;
            }
            let Ok((i, result)) = done_rx.recv() else { break };
            let result = match result {
                Ok(result) => result,
                Err(panic) => {
                    // Stop the others and let the workers go; the scope
                    // joins them, then the panic goes on up.
                    stop_all(&queue);
                    drop(job_tx);
                    std::panic::resume_unwind(panic);
                }
            };
            queue[i].slot = Slot::Done(result);
            running -= 1;
        }
        // Whatever still runs is not needed: stop it, then let the workers
        // go.
        stop_all(&queue);
        drop(job_tx);
    });
    if observer.cancelled() {
        return Err(AtlasError::Cancelled);
    }
    let Tree {
        mut branches,
        mut bifurcations,
        roots,
        orbit_count,
        ..
    } = tree;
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

/// What settling a generation's tasks grows: the branches kept, the
/// bifurcation points found on them, the curves later tasks are checked
/// against, what became of each root task, and the orbits so far.
#[derive(Default)]
struct Tree {
    branches: Vec<Branch>,
    bifurcations: Vec<Bifurcation>,
    curves: Vec<Curve>,
    roots: Vec<(usize, RootOutcome)>,
    orbit_count: usize,
}

impl Tree {
    /// `task` would walk the branch `existing`: its bifurcation point is
    /// linked to it.
    fn settle_duplicate(&mut self, task: &Task, existing: usize) {
        link_duplicate(&mut self.bifurcations, &self.branches, task, existing);
        if task.group > 0 {
            self.roots.push((task.group, RootOutcome::Duplicate(existing)));
        }
    }

    /// Keeps the branch `task` walked (and its mirror image, for a
    /// pitchfork's daughter) with the bifurcation points on it; returns
    /// the tasks of their daughters.
    fn settle_branch(&mut self, model: &Model, options: &AtlasOptions, task: &Task, result: TaskResult) -> Vec<Task> {
        let mut next = Vec::new();
        let id = self.branches.len();
        if task.group > 0 {
            self.roots.push((task.group, RootOutcome::Branch(id)));
        }
        // (A stopped walk settles as a duplicate; described here all the
        // same, should one ever come.)
        let orbits = match result.trace.stop {
            StopReason::Cancelled => described_orbits(model, task, &result.trace),
            _ => result.orbits,
        };
        let branch = branch_from(id, task, &result.trace, orbits);
        self.orbit_count += branch.orbits.len();
        let gait = branch.gait;
        self.curves.push(Curve::of(&branch, task.group));
        self.branches.push(branch);
        // A pitchfork's second daughter is the mirror image of the
        // first: add it right after the branch it mirrors.
        if let (Some(bif), Some(parent_subspace)) = (task.from_bifurcation, task.parent_subspace) {
            if let Some(swap) = (Breaking {
                from: parent_subspace,
                into: task.subspace,
            })
            .mirror()
            {
                let mirror_id = self.branches.len();
                let of = &self.branches[id];
                let orbits = match result.mirrored {
                    Some(orbits) => orbits,
                    None => mirror_orbits(model, &of.orbits, swap, options.threads),
                };
                let mirror = mirror_branch_with(mirror_id, of, swap, of.parent, Some(bif), orbits);
                self.orbit_count += mirror.orbits.len();
                self.curves.push(Curve::of(&mirror, 0));
                self.branches.push(mirror);
                self.bifurcations[bif].daughters.push(mirror_id);
            }
            self.bifurcations[bif].daughters.push(id);
        }
        for FoundPoint {
            located,
            daughter,
            other_side,
        } in result.points
        {
            let bif_id = self.bifurcations.len();
            let base = paper_label(gait, located.breaking.into)
                .map(str::to_string)
                .unwrap_or_else(|| format!("X{bif_id}"));
            let repeats = self
                .bifurcations
                .iter()
                .filter(|b: &&Bifurcation| b.label.starts_with(&base))
                .count();
            let label = if repeats == 0 {
                base
            } else {
                format!("{base}{}", repeats + 1)
            };
            self.bifurcations.push(Bifurcation {
                id: bif_id,
                label,
                speed: located.orbit.speed(),
                on_branch: id,
                into: located.breaking.into,
                daughters: Vec::new(),
                orbit: located.orbit,
            });
            let Some((first, direction)) = daughter else {
                continue;
            };
            let mut signs = vec![1.0];
            if located.breaking.mirror().is_none() {
                signs.push(-1.0);
            }
            for sign in signs {
                let start = if sign > 0.0 { Some(first) } else { other_side };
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
        next
    }
}

/// The next task of the queue to hand to a free worker: the first
/// waiting one from `settled` on that may run now. Tasks whose start lies
/// on a branch settled so far are passed over (they settle as
/// duplicates).
///
/// A root task (a homotopy sample's walk) is held back while an unsettled
/// root task before it, of another sample in the same subspace, is still
/// walking, or has walked a branch its start lies on: the samples of one
/// subspace mostly land on one branch (off centre, those of the centred
/// model's pronking and bounding branches all land on the bounding
/// branch), and would be walked for nothing. A sample in another
/// subspace, or the other direction of a sample, runs beside it. The next
/// task to settle, and any daughter, runs as soon as a worker is free.
///
/// Of the daughters, the one with the most unknowns runs first (the first
/// in the queue among equals): its walk costs the most per orbit (a
/// correction in the full subspace integrates 22 directions against 14
/// in the bounding one), and one in the full subspace is a leaf (no
/// subspace lies above it), so nothing waits on the others' daughters
/// behind it. Longest first: on the reference atlas the gallop's walk from
/// F (63 orbits, 40 % of the atlas's wall time) used to wait for a
/// 28-orbit front-sync walk queued before it.
///
/// Which tasks run early changes nothing kept: every task is settled in
/// order against the branches kept before it.
fn next_to_run(queue: &[Entry], curves: &[Curve], settled: usize) -> Option<usize> {
    let mut daughter: Option<usize> = None;
    for j in settled..queue.len() {
        if !matches!(queue[j].slot, Slot::Waiting) {
            continue;
        }
        let task = &queue[j].task;
        if walked_before(curves, task).is_some() {
            continue;
        }
        let held = task.group > 0
            && (settled..j).any(|k| {
                let earlier = &queue[k].task;
                if earlier.group == 0 || earlier.group == task.group || earlier.subspace != task.subspace {
                    return false;
                }
                match &queue[k].slot {
                    Slot::Running => true,
                    Slot::Done(result) => walked_before(&[Curve::walked(earlier, &result.trace)], task).is_some(),
                    _ => false,
                }
            });
        if held {
            continue;
        }
        // Root tasks precede the daughters in the queue.
        if j == settled || task.group > 0 {
            return Some(j);
        }
        if daughter.map_or(true, |d| task.subspace.unknowns() > queue[d].task.subspace.unknowns()) {
            daughter = Some(j);
        }
    }
    daughter
}

/// A task of [`grow_tree`]'s queue: the task, its generation (0 for
/// the roots), the stop its walk polls, and where it stands.
struct Entry {
    task: Task,
    generation: usize,
    stop: Arc<AtomicBool>,
    slot: Slot,
}

impl Entry {
    /// A task of `generation`, waiting.
    fn new(task: Task, generation: usize) -> Entry {
        Entry {
            task,
            generation,
            stop: Arc::default(),
            slot: Slot::Waiting,
        }
    }
}

/// Where a task of the queue stands ([`grow_tree`]).
enum Slot {
    /// Not yet dispatched.
    Waiting,
    /// On a worker.
    Running,
    /// Run, waiting for its turn to be settled.
    Done(TaskResult),
    /// Settled.
    Settled,
}

/// The observer a task runs with: the whole's progress and cancellation,
/// and its own stop (set when the task is no longer needed).
struct Stoppable<'a> {
    whole: &'a dyn Observer,
    stop: &'a AtomicBool,
}

impl Observer for Stoppable<'_> {
    fn progress(&self, progress: &Progress) {
        self.whole.progress(progress);
    }

    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.whole.cancelled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A root task of homotopy sample `group` (a daughter with 0) in
    /// `subspace`; the start is not looked at with no curves settled.
    fn task(group: usize, subspace: Subspace) -> Task {
        Task {
            subspace,
            start: OrbitVector::from([0.0; ORBIT_DIM]),
            direction: DVector::zeros(ORBIT_DIM),
            parent_subspace: None,
            parent_branch: None,
            from_bifurcation: None,
            origin: None,
            group,
        }
    }

    fn done(subspace: Subspace) -> Slot {
        Slot::Done(TaskResult {
            trace: Trace {
                subspace,
                points: Vec::new(),
                stop: StopReason::SpeedLimit,
            },
            orbits: Vec::new(),
            mirrored: None,
            points: Vec::new(),
        })
    }

    #[test]
    fn a_sample_waits_for_an_earlier_sample_of_its_subspace_but_not_for_others() {
        use Subspace::{Bounding, HindSync};
        let tasks = [
            task(1, Bounding),
            task(1, Bounding),
            task(2, Bounding),
            task(3, HindSync),
            task(3, HindSync),
            task(0, HindSync),
        ];
        let entries = || -> Vec<Entry> { tasks.iter().map(|t| Entry::new(t.clone(), 0)).collect() };
        let mut queue = entries();
        let run = |queue: &mut Vec<Entry>, settled: usize| {
            let next = next_to_run(queue, &[], settled);
            if let Some(j) = next {
                queue[j].slot = Slot::Running;
            }
            next
        };
        // The next to settle, then the other direction of its sample.
        assert_eq!(run(&mut queue, 0), Some(0));
        assert_eq!(run(&mut queue, 0), Some(1));
        // Sample 2 would likely walk sample 1's branch: held back; the
        // hind-sync sample runs beside them, both directions, and so does
        // a daughter.
        assert_eq!(run(&mut queue, 0), Some(3));
        assert_eq!(run(&mut queue, 0), Some(4));
        assert_eq!(run(&mut queue, 0), Some(5));
        assert_eq!(run(&mut queue, 0), None);
        // Sample 1's walks done but not settled (a walk of no points, which
        // sample 2's start does not lie on): sample 2 may run.
        queue[0].slot = done(Bounding);
        queue[1].slot = done(Bounding);
        assert_eq!(run(&mut queue, 0), Some(2));
        assert_eq!(run(&mut queue, 2), None);
        // Sample 2 waiting as the next to settle: it runs, whatever else
        // is held.
        let mut queue = entries();
        queue[0].slot = Slot::Settled;
        queue[1].slot = Slot::Settled;
        assert_eq!(run(&mut queue, 2), Some(2));
    }

    #[test]
    fn the_next_to_settle_runs_first_then_the_daughters_with_most_unknowns() {
        use Subspace::{Bounding, FrontSync, Full, HindSync};
        let mut queue: Vec<Entry> = [Bounding, Bounding, FrontSync, Full, HindSync]
            .into_iter()
            .map(|s| Entry::new(task(0, s), 0))
            .collect();
        let mut order = Vec::new();
        while let Some(j) = next_to_run(&queue, &[], 0) {
            queue[j].slot = Slot::Running;
            order.push(j);
        }
        assert_eq!(order, [0, 3, 2, 4, 1]);
    }
}

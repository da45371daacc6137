//! An atlas in the store: the `branches` and `bifurcations` tables and
//! the branch orbits of `orbits`, written and read in one piece.

use super::codec::*;
use super::orbits::{fetch_orbits, insert_orbit, ORBIT_SELECT};
use super::*;

/// A row of `branches`, with the number of its orbits: the atlas's
/// [`Branch`] without its orbits (read them with [`Store::branch_orbits`]).
#[derive(Clone, Debug)]
pub struct BranchRow {
    pub id: i64,
    pub model_id: String,
    /// The branch; `orbits` is empty.
    pub branch: Branch,
    pub orbit_count: i64,
}

/// A row of `bifurcations`.
#[derive(Clone, Debug)]
pub struct BifurcationRow {
    pub id: i64,
    pub model_id: String,
    pub bifurcation: Bifurcation,
}

pub(super) const BRANCH_SELECT: &str =
    "SELECT b.id, b.model_id, b.idx, b.gait, b.gaits, b.subspace, b.parent_idx, b.from_bifurcation, \
     b.mirror_of_idx, b.permutation, b.speed_min, b.speed_max, b.stop_reason, \
     (SELECT COUNT(*) FROM orbits o WHERE o.branch_id = b.id AND o.solved = 0) AS orbit_count FROM branches b";

/// A row of [`BRANCH_SELECT`] as its columns decode.
#[derive(sqlx::FromRow)]
struct BranchRecord {
    id: i64,
    model_id: String,
    idx: i64,
    gait: String,
    gaits: Json<Vec<Gait>>,
    subspace: String,
    parent_idx: Option<i64>,
    from_bifurcation: Option<i64>,
    mirror_of_idx: Option<i64>,
    permutation: Option<Json<Permutation>>,
    speed_min: f64,
    speed_max: f64,
    stop_reason: Json<StopReason>,
    orbit_count: i64,
}

impl TryFrom<BranchRecord> for BranchRow {
    type Error = StoreError;

    fn try_from(r: BranchRecord) -> Result<Self, StoreError> {
        let t = "branches";
        Ok(BranchRow {
            id: r.id,
            model_id: r.model_id,
            branch: Branch {
                id: r.idx as usize,
                gait: parse_gait(t, &r.gait)?,
                gaits: r.gaits.0,
                subspace: parse_subspace(t, &r.subspace)?,
                parent: opt_usize(r.parent_idx),
                from_bifurcation: opt_usize(r.from_bifurcation),
                mirror_of: opt_usize(r.mirror_of_idx),
                permutation: r.permutation.map(|p| p.0),
                speed_min: r.speed_min,
                speed_max: r.speed_max,
                stop_reason: r.stop_reason.0,
                orbits: Vec::new(),
            },
            orbit_count: r.orbit_count,
        })
    }
}

/// A row of `bifurcations` as its columns decode.
#[derive(sqlx::FromRow)]
struct BifurcationRecord {
    id: i64,
    model_id: String,
    idx: i64,
    label: String,
    speed: f64,
    on_branch_idx: i64,
    into_subspace: String,
    daughters: Json<Vec<usize>>,
    /// 22 little-endian `f64`.
    orbit: Vec<u8>,
}

impl TryFrom<BifurcationRecord> for BifurcationRow {
    type Error = StoreError;

    fn try_from(r: BifurcationRecord) -> Result<Self, StoreError> {
        let t = "bifurcations";
        Ok(BifurcationRow {
            id: r.id,
            model_id: r.model_id,
            bifurcation: Bifurcation {
                id: r.idx as usize,
                label: r.label,
                speed: r.speed,
                on_branch: r.on_branch_idx as usize,
                into: parse_subspace(t, &r.into_subspace)?,
                daughters: r.daughters.0,
                orbit: blob_to_orbit(t, &r.orbit)?,
            },
        })
    }
}

impl Store {
    /// Writes an atlas (all its branches, orbits and bifurcations, replacing
    /// any earlier one) and marks the model ready, in one transaction.
    /// Cached answers keep their rows; each `(orbit id, branch index)` of
    /// `links` links one to the new atlas's branch it lies on (the others
    /// are left without a branch).
    pub async fn write_atlas(&self, model_id: &str, atlas: &Atlas, links: &[(i64, usize)]) -> Result<(), StoreError> {
        // A targeted atlas holds only the gaits of its scope: it is no
        // answer to "which gaits does this model have".
        if let Some(scope) = atlas.scope {
            return Err(StoreError::Targeted(scope));
        }
        let mut tx = self.pool.begin().await?;
        // Solved orbits outlive the atlas they were solved on (a wider one
        // replaces it): they keep their rows and ids, not the link to a
        // branch that is gone.
        sqlx::query("UPDATE orbits SET branch_id = NULL WHERE model_id = $1 AND solved = 1")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM orbits WHERE model_id = $1 AND solved = 0")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM bifurcations WHERE model_id = $1")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM branches WHERE model_id = $1")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        for branch in &atlas.branches {
            let branch_id = next_id(&mut tx, IdSequence::Branches).await?;
            sqlx::query(
                "INSERT INTO branches (id, model_id, idx, gait, gaits, subspace, parent_idx, from_bifurcation, \
                 mirror_of_idx, permutation, speed_min, speed_max, stop_reason) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)",
            )
            .bind(branch_id)
            .bind(model_id)
            .bind(branch.id as i64)
            .bind(branch.gait.name())
            .bind(to_json(&branch.gaits))
            .bind(subspace_text(branch.subspace))
            .bind(branch.parent.map(|v| v as i64))
            .bind(branch.from_bifurcation.map(|v| v as i64))
            .bind(branch.mirror_of.map(|v| v as i64))
            .bind(branch.permutation.map(|p| to_json(&p)))
            .bind(branch.speed_min)
            .bind(branch.speed_max)
            .bind(to_json(&branch.stop_reason))
            .execute(&mut *tx)
            .await?;
            for (seq, orbit) in branch.orbits.iter().enumerate() {
                insert_orbit(&mut tx, model_id, Some(branch_id), Some(seq as i64), None, 0, orbit).await?;
            }
        }
        for b in &atlas.bifurcations {
            sqlx::query(
                "INSERT INTO bifurcations (model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(model_id)
            .bind(b.id as i64)
            .bind(&b.label)
            .bind(b.speed)
            .bind(b.on_branch as i64)
            .bind(subspace_text(b.into))
            .bind(to_json(&b.daughters))
            .bind(f64s_to_blob(b.orbit.0.iter().copied()))
            .execute(&mut *tx)
            .await?;
        }
        for &(id, index) in links {
            sqlx::query(
                "UPDATE orbits SET branch_id = (SELECT id FROM branches WHERE model_id = $1 AND idx = $2) \
                 WHERE id = $3 AND model_id = $4 AND solved = 1",
            )
            .bind(model_id)
            .bind(index as i64)
            .bind(id)
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        }
        let now = self.dialect.now();
        sqlx::query(&format!(
            "UPDATE models SET atlas_status = 'ready', atlas_error = NULL, atlas_at = {now}, atlas_seeding = $1, \
             atlas_version = $2, atlas_window = $3 WHERE id = $4"
        ))
        .bind(to_json(&atlas.seeding))
        .bind(ATLAS_VERSION)
        .bind(to_json(&atlas.window))
        .bind(model_id)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// The stored atlas of a model, if it is ready, with the model of
    /// the model's row.
    pub async fn load_atlas(&self, model_id: &str) -> Result<Option<Atlas>, StoreError> {
        let row = match self.model(model_id).await? {
            Some(m) if m.atlas_status == AtlasStatus::Ready => m,
            _ => return Ok(None),
        };
        let model = row
            .params
            .build()
            .map_err(|e| corrupt("models", format!("model {model_id}: {e}")))?;
        let window = row.atlas_window.unwrap_or(super::models::LEGACY_WINDOW);
        let seeding = row.atlas_seeding.unwrap_or_default();
        let rows = self.branches(model_id).await?;
        let mut branches = Vec::with_capacity(rows.len());
        for row in rows {
            let orbits = self.branch_orbits(row.id).await?.into_iter().map(|o| o.orbit).collect();
            branches.push(Branch { orbits, ..row.branch });
        }
        let bifurcations = self
            .bifurcations(model_id)
            .await?
            .into_iter()
            .map(|b| b.bifurcation)
            .collect();
        Ok(Some(Atlas {
            model,
            window,
            // Only whole atlases are stored (`write_atlas`).
            scope: None,
            branches,
            bifurcations,
            seeding,
        }))
    }

    /// The branches of a model, in atlas order.
    pub async fn branches(&self, model_id: &str) -> Result<Vec<BranchRow>, StoreError> {
        sqlx::query_as::<_, BranchRecord>(&format!("{BRANCH_SELECT} WHERE b.model_id = $1 ORDER BY b.idx"))
            .bind(model_id)
            .fetch_all(&self.pool)
            .await?
            .into_iter()
            .map(BranchRow::try_from)
            .collect()
    }

    pub async fn branch(&self, id: i64) -> Result<Option<BranchRow>, StoreError> {
        sqlx::query_as::<_, BranchRecord>(&format!("{BRANCH_SELECT} WHERE b.id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .map(BranchRow::try_from)
            .transpose()
    }

    /// The public id of branch `index` of a model's atlas.
    pub async fn branch_id(&self, model_id: &str, index: usize) -> Result<Option<i64>, StoreError> {
        Ok(
            sqlx::query_scalar("SELECT id FROM branches WHERE model_id = $1 AND idx = $2")
                .bind(model_id)
                .bind(index as i64)
                .fetch_optional(&self.pool)
                .await?,
        )
    }

    /// The atlas orbits of a branch, in continuation order.
    pub async fn branch_orbits(&self, branch_id: i64) -> Result<Vec<OrbitRow>, StoreError> {
        let sql = format!("{ORBIT_SELECT} WHERE branch_id = $1 AND solved = 0 ORDER BY seq");
        fetch_orbits(sqlx::query_as(&sql).bind(branch_id), &self.pool).await
    }

    pub async fn bifurcations(&self, model_id: &str) -> Result<Vec<BifurcationRow>, StoreError> {
        sqlx::query_as::<_, BifurcationRecord>(
            "SELECT id, model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit \
             FROM bifurcations WHERE model_id = $1 ORDER BY idx",
        )
        .bind(model_id)
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(BifurcationRow::try_from)
        .collect()
    }
}

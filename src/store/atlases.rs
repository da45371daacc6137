//! An atlas in the store: the `branches` and `bifurcations` tables and
//! the branch orbits of `orbits`, written and read in one piece.

use super::codec::*;
use super::orbits::{insert_orbit, orbit_from_row, ORBIT_SELECT};
use super::*;

/// A row of `branches`, with the number of its orbits.
#[derive(Clone, Debug)]
pub struct BranchRow {
    pub id: i64,
    pub model_id: String,
    pub index: usize,
    pub gait: Gait,
    /// Every gait along the branch, in order of appearance.
    pub gaits: Vec<Gait>,
    pub subspace: Subspace,
    pub parent: Option<usize>,
    pub from_bifurcation: Option<usize>,
    pub mirror_of: Option<usize>,
    /// The leg swap that maps the branch to `mirror_of`.
    pub permutation: Option<Permutation>,
    pub speed_min: f64,
    pub speed_max: f64,
    pub stop_reason: StopReason,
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

pub(super) fn branch_from_row(row: &SqliteRow) -> Result<BranchRow, StoreError> {
    let t = "branches";
    Ok(BranchRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        index: row.try_get::<i64, _>("idx")? as usize,
        gait: parse_gait(t, &row.try_get::<String, _>("gait")?)?,
        gaits: parse_json(t, &row.try_get::<String, _>("gaits")?)?,
        subspace: parse_subspace(t, &row.try_get::<String, _>("subspace")?)?,
        parent: opt_usize(row.try_get("parent_idx")?),
        from_bifurcation: opt_usize(row.try_get("from_bifurcation")?),
        mirror_of: opt_usize(row.try_get("mirror_of_idx")?),
        permutation: row
            .try_get::<Option<String>, _>("permutation")?
            .map(|text| parse_json(t, &text))
            .transpose()?,
        speed_min: row.try_get("speed_min")?,
        speed_max: row.try_get("speed_max")?,
        stop_reason: parse_json(t, &row.try_get::<String, _>("stop_reason")?)?,
        orbit_count: row.try_get("orbit_count")?,
    })
}

impl Store {
    /// Writes an atlas (all its branches, orbits and bifurcations, replacing
    /// any earlier one) and marks the model ready, in one transaction.
    pub async fn write_atlas(&self, model_id: &str, atlas: &Atlas) -> Result<(), StoreError> {
        let mut tx = self.pool.begin().await?;
        sqlx::query("DELETE FROM orbits WHERE model_id = ? AND solved = 0")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM bifurcations WHERE model_id = ?")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM branches WHERE model_id = ?")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        for branch in &atlas.branches {
            let branch_id: i64 = sqlx::query(
                "INSERT INTO branches (model_id, idx, gait, gaits, subspace, parent_idx, from_bifurcation, mirror_of_idx, \
                 permutation, speed_min, speed_max, stop_reason) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
            )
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
            .fetch_one(&mut *tx)
            .await?
            .try_get("id")?;
            for (seq, orbit) in branch.orbits.iter().enumerate() {
                insert_orbit(&mut tx, model_id, Some(branch_id), Some(seq as i64), None, 0, orbit).await?;
            }
        }
        for b in &atlas.bifurcations {
            sqlx::query(
                "INSERT INTO bifurcations (model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit) \
                 VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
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
        sqlx::query(&format!(
            "UPDATE models SET atlas_status = 'ready', atlas_error = NULL, atlas_at = {NOW}, atlas_seeding = ?, \
             atlas_version = ? WHERE id = ?"
        ))
        .bind(to_json(&atlas.seeding))
        .bind(ATLAS_VERSION)
        .bind(model_id)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// The stored atlas of a model, if it is ready.
    pub async fn load_atlas(&self, model_id: &str) -> Result<Option<Atlas>, StoreError> {
        let seeding = match self.model(model_id).await? {
            Some(m) if m.atlas_status == AtlasStatus::Ready => m.atlas_seeding.unwrap_or_default(),
            _ => return Ok(None),
        };
        let rows = self.branches(model_id).await?;
        let mut branches = Vec::with_capacity(rows.len());
        for row in rows {
            let orbits = self.branch_orbits(row.id).await?.into_iter().map(|o| o.orbit).collect();
            branches.push(Branch {
                id: row.index,
                gait: row.gait,
                gaits: row.gaits,
                subspace: row.subspace,
                parent: row.parent,
                from_bifurcation: row.from_bifurcation,
                mirror_of: row.mirror_of,
                permutation: row.permutation,
                speed_min: row.speed_min,
                speed_max: row.speed_max,
                stop_reason: row.stop_reason,
                orbits,
            });
        }
        let bifurcations = self
            .bifurcations(model_id)
            .await?
            .into_iter()
            .map(|b| b.bifurcation)
            .collect();
        Ok(Some(Atlas {
            branches,
            bifurcations,
            seeding,
        }))
    }

    /// The branches of a model, in atlas order.
    pub async fn branches(&self, model_id: &str) -> Result<Vec<BranchRow>, StoreError> {
        let rows = sqlx::query(&format!("{BRANCH_SELECT} WHERE b.model_id = ? ORDER BY b.idx"))
            .bind(model_id)
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(branch_from_row).collect()
    }

    pub async fn branch(&self, id: i64) -> Result<Option<BranchRow>, StoreError> {
        let row = sqlx::query(&format!("{BRANCH_SELECT} WHERE b.id = ?"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(branch_from_row).transpose()
    }

    /// The public id of branch `index` of a model's atlas.
    pub async fn branch_id(&self, model_id: &str, index: usize) -> Result<Option<i64>, StoreError> {
        let row = sqlx::query("SELECT id FROM branches WHERE model_id = ? AND idx = ?")
            .bind(model_id)
            .bind(index as i64)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.map(|r| r.try_get("id")).transpose()?)
    }

    /// The atlas orbits of a branch, in continuation order.
    pub async fn branch_orbits(&self, branch_id: i64) -> Result<Vec<OrbitRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "{ORBIT_SELECT} WHERE branch_id = ? AND solved = 0 ORDER BY seq"
        ))
        .bind(branch_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(orbit_from_row).collect()
    }

    pub async fn bifurcations(&self, model_id: &str) -> Result<Vec<BifurcationRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit \
             FROM bifurcations WHERE model_id = ? ORDER BY idx",
        )
        .bind(model_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                let t = "bifurcations";
                Ok(BifurcationRow {
                    id: row.try_get("id")?,
                    model_id: row.try_get("model_id")?,
                    bifurcation: Bifurcation {
                        id: row.try_get::<i64, _>("idx")? as usize,
                        label: row.try_get("label")?,
                        speed: row.try_get("speed")?,
                        on_branch: row.try_get::<i64, _>("on_branch_idx")? as usize,
                        into: parse_subspace(t, &row.try_get::<String, _>("into_subspace")?)?,
                        daughters: parse_json(t, &row.try_get::<String, _>("daughters")?)?,
                        orbit: blob_to_orbit(t, &row.try_get::<Vec<u8>, _>("orbit")?)?,
                    },
                })
            })
            .collect()
    }
}

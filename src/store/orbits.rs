//! The `orbits` table: one row per orbit, of a branch or solved for a
//! gait request (`solved = 1`, with the speed it was asked at).

use super::codec::*;
use super::*;

/// A row of `orbits`.
#[derive(Clone, Debug)]
pub struct OrbitRow {
    pub id: i64,
    pub model_id: String,
    /// The branch (public id) the orbit lies on or was corrected from.
    pub branch_id: Option<i64>,
    /// Position on the branch, for atlas orbits.
    pub seq: Option<i64>,
    /// The speed a solved orbit was requested at.
    pub request_speed: Option<f64>,
    pub orbit: BranchOrbit,
}

pub(super) const ORBIT_SELECT: &str =
    "SELECT id, model_id, branch_id, seq, request_speed, gait, speed, dphi, period, mean_speed, \
     stable, max_abs_residual, orbit, multipliers FROM orbits";

pub(super) async fn insert_orbit(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    model_id: &str,
    branch_id: Option<i64>,
    seq: Option<i64>,
    request_speed: Option<f64>,
    rank: i64,
    o: &BranchOrbit,
) -> Result<i64, StoreError> {
    let id = next_id(tx, IdSequence::Orbits).await?;
    sqlx::query(
        "INSERT INTO orbits (id, model_id, branch_id, seq, solved, request_speed, gait, speed, dphi, period, \
         mean_speed, stable, max_abs_residual, orbit, multipliers, rank, atlas_version) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17)",
    )
    .bind(id)
    .bind(model_id)
    .bind(branch_id)
    .bind(seq)
    .bind(request_speed.is_some() as i64)
    .bind(request_speed)
    .bind(o.gait.name())
    .bind(o.speed)
    .bind(o.dphi)
    .bind(o.period)
    .bind(o.mean_speed)
    .bind(o.stable as i64)
    .bind(o.max_abs_residual)
    .bind(f64s_to_blob(o.orbit.0.iter().copied()))
    .bind(f64s_to_blob(o.multipliers.iter().flat_map(|m| *m)))
    .bind(rank)
    .bind(ATLAS_VERSION)
    .execute(&mut **tx)
    .await?;
    Ok(id)
}

/// A row of `orbits` as [`ORBIT_SELECT`]'s columns decode; [`OrbitRow`]
/// is what it means. Speed, pitch rate, period, gait, footfalls and
/// suspension are functions of the 22 numbers: those columns are for
/// queries, and not read back.
#[derive(sqlx::FromRow)]
pub(super) struct OrbitRecord {
    id: i64,
    model_id: String,
    branch_id: Option<i64>,
    seq: Option<i64>,
    request_speed: Option<f64>,
    mean_speed: f64,
    /// 0 or 1.
    stable: i64,
    max_abs_residual: f64,
    /// 22 little-endian `f64`.
    orbit: Vec<u8>,
    /// (re, im) pairs of little-endian `f64`.
    multipliers: Vec<u8>,
}

impl TryFrom<OrbitRecord> for OrbitRow {
    type Error = StoreError;

    fn try_from(r: OrbitRecord) -> Result<Self, StoreError> {
        let t = "orbits";
        let multipliers = blob_to_f64s(t, &r.multipliers)?;
        if multipliers.len() % 2 != 0 {
            return Err(corrupt(t, "odd number of multiplier parts"));
        }
        Ok(OrbitRow {
            id: r.id,
            model_id: r.model_id,
            branch_id: r.branch_id,
            seq: r.seq,
            request_speed: r.request_speed,
            orbit: BranchOrbit::new(
                blob_to_orbit(t, &r.orbit)?,
                r.mean_speed,
                multipliers.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
                r.stable != 0,
                r.max_abs_residual,
            ),
        })
    }
}

/// The orbits a query of [`ORBIT_SELECT`] finds, in its order.
pub(super) async fn fetch_orbits<'q>(
    query: sqlx::query::QueryAs<'q, sqlx::Any, OrbitRecord, sqlx::any::AnyArguments<'q>>,
    pool: &AnyPool,
) -> Result<Vec<OrbitRow>, StoreError> {
    query
        .fetch_all(pool)
        .await?
        .into_iter()
        .map(OrbitRow::try_from)
        .collect()
}

impl Store {
    /// The cached answer to "gait at speed" on a model: its first orbit
    /// (the most stable), of the current [`ATLAS_VERSION`].
    pub async fn solved_orbit(&self, model_id: &str, gait: Gait, speed: f64) -> Result<Option<OrbitRow>, StoreError> {
        Ok(self.solved_orbits(model_id, gait, speed).await?.into_iter().next())
    }

    /// Every cached orbit of the answer to "gait at speed", in rank order
    /// (empty when the request was not answered by this atlas version).
    pub async fn solved_orbits(&self, model_id: &str, gait: Gait, speed: f64) -> Result<Vec<OrbitRow>, StoreError> {
        let sql = format!(
            "{ORBIT_SELECT} WHERE model_id = $1 AND solved = 1 AND gait = $2 AND request_speed = $3 \
             AND atlas_version = $4 ORDER BY rank"
        );
        let query = sqlx::query_as(&sql)
            .bind(model_id)
            .bind(gait.name())
            .bind(speed)
            .bind(ATLAS_VERSION);
        fetch_orbits(query, &self.pool).await
    }

    /// Caches the answer to a request (every orbit of the gait at the
    /// speed, each with the index of the stored atlas's branch it was
    /// corrected from, or `None` when it was solved on an atlas that is
    /// not stored (a targeted one); first the one to lead with), keeping an earlier answer to the
    /// same request, and returns the ids of the cached rows in rank order.
    pub async fn insert_solved(
        &self,
        model_id: &str,
        request_speed: f64,
        orbits: &[(Option<usize>, BranchOrbit)],
    ) -> Result<Vec<i64>, StoreError> {
        let Some((_, first)) = orbits.first() else {
            return Ok(Vec::new());
        };
        let existing = self.solved_orbits(model_id, first.gait, request_speed).await?;
        if !existing.is_empty() {
            return Ok(existing.into_iter().map(|row| row.id).collect());
        }
        let mut branch_ids = Vec::with_capacity(orbits.len());
        for (index, _) in orbits {
            branch_ids.push(match index {
                Some(index) => self.branch_id(model_id, *index).await?,
                None => None,
            });
        }
        let mut tx = self.pool.begin().await?;
        let mut ids = Vec::with_capacity(orbits.len());
        for (rank, ((_, orbit), branch_id)) in orbits.iter().zip(branch_ids).enumerate() {
            ids.push(
                insert_orbit(
                    &mut tx,
                    model_id,
                    branch_id,
                    None,
                    Some(request_speed),
                    rank as i64,
                    orbit,
                )
                .await?,
            );
        }
        tx.commit().await?;
        Ok(ids)
    }

    /// Every cached answer of a model (of this atlas version), oldest
    /// first: the orbits a new atlas links to its branches
    /// ([`Store::write_atlas`]).
    pub async fn solved_of_model(&self, model_id: &str) -> Result<Vec<OrbitRow>, StoreError> {
        let sql = format!("{ORBIT_SELECT} WHERE model_id = $1 AND solved = 1 AND atlas_version = $2 ORDER BY id");
        fetch_orbits(sqlx::query_as(&sql).bind(model_id).bind(ATLAS_VERSION), &self.pool).await
    }

    pub async fn orbit(&self, id: i64) -> Result<Option<OrbitRow>, StoreError> {
        sqlx::query_as::<_, OrbitRecord>(&format!("{ORBIT_SELECT} WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .map(OrbitRow::try_from)
            .transpose()
    }

    pub async fn count_orbits(&self) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar("SELECT COUNT(*) FROM orbits")
            .fetch_one(&self.pool)
            .await?)
    }
}

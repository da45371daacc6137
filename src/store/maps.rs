//! The `maps` table: cached existence maps, keyed by the model and the
//! normalised request ([`gaitd_core::map::MapRequest`], by its canonical
//! JSON), kept as JSON and as CSV.

use super::codec::*;
use super::*;
use gaitd_core::map::MapRequest;

/// A row of `maps`: a cached map.
#[derive(Clone, Debug)]
pub struct MapRow {
    pub id: i64,
    pub model_id: String,
    pub request: MapRequest,
    /// The map ([`gaitd_core::map::ExistenceMap`]) as JSON.
    pub map: serde_json::Value,
    /// The same as CSV ([`gaitd_core::map::ExistenceMap::to_csv`]).
    pub csv: String,
    pub created_at: String,
}

const MAP_SELECT: &str = "SELECT id, model_id, request, map, csv, created_at FROM maps";

/// A row of `maps` as its columns decode.
#[derive(sqlx::FromRow)]
struct MapRecord {
    id: i64,
    model_id: String,
    request: Json<MapRequest>,
    map: Json<serde_json::Value>,
    csv: String,
    created_at: String,
}

impl From<MapRecord> for MapRow {
    fn from(r: MapRecord) -> Self {
        MapRow {
            id: r.id,
            model_id: r.model_id,
            request: r.request.0,
            map: r.map.0,
            csv: r.csv,
            created_at: r.created_at,
        }
    }
}

impl Store {
    /// The cached map for a request on a model.
    pub async fn map(&self, model_id: &str, request: &MapRequest) -> Result<Option<MapRow>, StoreError> {
        Ok(
            sqlx::query_as::<_, MapRecord>(&format!("{MAP_SELECT} WHERE model_id = $1 AND request = $2"))
                .bind(model_id)
                .bind(crate::job::map_key(request))
                .fetch_optional(&self.pool)
                .await?
                .map(MapRow::from),
        )
    }

    /// A cached map by its id.
    pub async fn map_by_id(&self, id: i64) -> Result<Option<MapRow>, StoreError> {
        Ok(sqlx::query_as::<_, MapRecord>(&format!("{MAP_SELECT} WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .map(MapRow::from))
    }

    /// Caches a map (keeping an earlier one for the same request) and
    /// returns the id of the cached row.
    pub async fn insert_map(
        &self,
        model_id: &str,
        request: &MapRequest,
        map: &serde_json::Value,
        csv: &str,
    ) -> Result<i64, StoreError> {
        sqlx::query(
            "INSERT INTO maps (model_id, request, map, csv) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (model_id, request) DO NOTHING",
        )
        .bind(model_id)
        .bind(crate::job::map_key(request))
        .bind(to_json(map))
        .bind(csv)
        .execute(&self.pool)
        .await?;
        match self.map(model_id, request).await? {
            Some(row) => Ok(row.id),
            None => Err(corrupt("maps", "a map just inserted cannot be read back")),
        }
    }
}

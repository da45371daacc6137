//! An atlas stored by an older version of the atlas algorithm is not
//! served (`gaitd::store::ATLAS_VERSION`): the model counts as having none,
//! so its atlas is recomputed; its rows stay readable by id.

use gaitd::store::{AtlasStatus, Store, ATLAS_VERSION};
use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::gait::Gait;
use gaitd_core::model::ModelParams;
use gaitd_core::observe::Silent;

#[tokio::test]
async fn an_atlas_of_an_older_version_is_not_served() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gaitd.db");
    let params = ModelParams::default();
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let solution = atlas.solve(Gait::BG, 5.0).unwrap();
    let (model_id, orbit_id) = {
        let store = Store::open(&path).await.unwrap();
        let id = store.upsert_model(&params).await.unwrap();
        store.write_atlas(&id, &atlas, &[]).await.unwrap();
        let ids = store
            .insert_solved(&id, 5.0, &[(Some(solution.branch), solution.orbit.clone())])
            .await
            .unwrap();
        assert_eq!(
            store.model(&id).await.unwrap().unwrap().atlas_status,
            AtlasStatus::Ready
        );
        assert!(store.load_atlas(&id).await.unwrap().is_some());
        assert_eq!(
            store.solved_orbit(&id, Gait::BG, 5.0).await.unwrap().unwrap().id,
            ids[0]
        );
        store.close().await;
        (id, ids[0])
    };
    // The same rows, as an older version would have left them.
    {
        let options = sqlx::sqlite::SqliteConnectOptions::new().filename(&path);
        let pool = sqlx::SqlitePool::connect_with(options).await.unwrap();
        sqlx::query("UPDATE models SET atlas_version = ?")
            .bind(ATLAS_VERSION - 1)
            .execute(&pool)
            .await
            .unwrap();
        sqlx::query("UPDATE orbits SET atlas_version = ?")
            .bind(ATLAS_VERSION - 1)
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = Store::open(&path).await.unwrap();
    let row = store.model(&model_id).await.unwrap().unwrap();
    assert_eq!(row.atlas_status, AtlasStatus::None);
    assert!(store.load_atlas(&model_id).await.unwrap().is_none());
    assert!(store.solved_orbit(&model_id, Gait::BG, 5.0).await.unwrap().is_none());
    // The old row is still there by id (links handed out keep working).
    assert!(store.orbit(orbit_id).await.unwrap().is_some());
    // A recomputed answer is stored beside it and served.
    let ids = store
        .insert_solved(&model_id, 5.0, &[(Some(solution.branch), solution.orbit.clone())])
        .await
        .unwrap();
    assert_ne!(ids[0], orbit_id);
    assert_eq!(
        store.solved_orbit(&model_id, Gait::BG, 5.0).await.unwrap().unwrap().id,
        ids[0]
    );
    store.write_atlas(&model_id, &atlas, &[]).await.unwrap();
    assert_eq!(
        store.model(&model_id).await.unwrap().unwrap().atlas_status,
        AtlasStatus::Ready
    );
    store.close().await;
}

/// An atlas stored before atlases kept their window reads back with the
/// window of the service then, and with its model from the model's row.
#[tokio::test]
async fn an_atlas_stored_without_its_window_reads_back_with_the_legacy_window() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gaitd.db");
    let params = ModelParams::default();
    let model = params.build().unwrap();
    let options = AtlasOptions {
        max_speed: 3.0,
        ..AtlasOptions::default()
    };
    let atlas = compute(&model, &options, &Silent).unwrap();
    assert_eq!(atlas.window, (0.0, 3.0));
    let store = Store::open(&path).await.unwrap();
    let id = store.upsert_model(&params).await.unwrap();
    store.write_atlas(&id, &atlas, &[]).await.unwrap();
    let loaded = store.load_atlas(&id).await.unwrap().unwrap();
    assert_eq!(loaded.window, (0.0, 3.0));
    assert_eq!(loaded.model.params, params);
    store.close().await;
    {
        let options = sqlx::sqlite::SqliteConnectOptions::new().filename(&path);
        let pool = sqlx::SqlitePool::connect_with(options).await.unwrap();
        sqlx::query("UPDATE models SET atlas_window = NULL")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = Store::open(&path).await.unwrap();
    let loaded = store.load_atlas(&id).await.unwrap().unwrap();
    assert_eq!(loaded.window, gaitd::store::LEGACY_WINDOW);
    assert_eq!(loaded.model.params, params);
    assert_eq!(loaded.branches.len(), atlas.branches.len());
    store.close().await;
}

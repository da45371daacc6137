//! The test PostgreSQL server's databases, for the API suite's harness
//! (`tests/api/harness.rs`) and the replica tests (`tests/replicas.rs`).

use sqlx::Connection;

/// The URL of database `name` on the server at `server` (a URL of one of
/// its databases), created first if it does not exist.
pub async fn database_on(server: &str, name: &str) -> String {
    let mut admin = sqlx::PgConnection::connect(server)
        .await
        .expect("the test PostgreSQL server");
    let exists: Option<i32> = sqlx::query_scalar("SELECT 1 FROM pg_database WHERE datname = $1")
        .bind(name)
        .fetch_optional(&mut admin)
        .await
        .unwrap();
    if exists.is_none() {
        sqlx::query(&format!("CREATE DATABASE {name}"))
            .execute(&mut admin)
            .await
            .unwrap();
    }
    admin.close().await.unwrap();
    let mut url = url::Url::parse(server).expect("a PostgreSQL URL");
    url.set_path(name);
    url.to_string()
}

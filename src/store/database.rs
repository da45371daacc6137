//! Which database a [`Store`](super::Store) is on, and the little SQL
//! that differs between the two: an embedded SQLite file (the default)
//! or a PostgreSQL server shared by several replicas.
//!
//! Both are reached through sqlx's `Any` driver, so every query of the
//! store is written once, in the SQL both accept (`$N` placeholders,
//! `ON CONFLICT`, `RETURNING`), and the same code and the same tests
//! run on both. What cannot be written once is here: the timestamp
//! expressions (`Dialect::now`, `Dialect::ago`), the column that
//! orders rows by insertion (`Dialect::insertion_order`), and the
//! migrations (`migrations/sqlite`, `migrations/postgres`: the same
//! tables, columns and constraints in each dialect).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use percent_encoding::{utf8_percent_encode, AsciiSet, CONTROLS};

/// Where the store lives: a SQLite file, or a PostgreSQL URL.
#[derive(Clone, PartialEq, Eq)]
pub enum Database {
    /// An SQLite file, created with its schema if missing.
    Sqlite(PathBuf),
    /// A PostgreSQL server: `postgres://user[:password]@host[:port]/db`.
    Postgres(String),
}

impl Database {
    /// The database `text` names: a `postgres://` or `postgresql://` URL,
    /// a `sqlite://PATH` or `sqlite:PATH` URL, or else a file path.
    pub fn parse(text: &str) -> Database {
        if text.starts_with("postgres://") || text.starts_with("postgresql://") {
            return Database::Postgres(text.to_string());
        }
        let path = text
            .strip_prefix("sqlite://")
            .or_else(|| text.strip_prefix("sqlite:"))
            .unwrap_or(text);
        Database::Sqlite(PathBuf::from(path))
    }

    /// The SQLite file, if it is one.
    pub fn sqlite_path(&self) -> Option<&Path> {
        match self {
            Database::Sqlite(path) => Some(path),
            Database::Postgres(_) => None,
        }
    }

    pub(super) fn dialect(&self) -> Dialect {
        match self {
            Database::Sqlite(_) => Dialect::Sqlite,
            Database::Postgres(_) => Dialect::Postgres,
        }
    }

    /// The URL sqlx connects to. A SQLite path is percent-encoded where
    /// sqlx would read it as URL syntax (`%`, `?`, `#`), and opened
    /// read-write-create.
    pub(super) fn url(&self) -> Result<String, String> {
        match self {
            // sqlx 0.8.6's `Any` driver binds a NULL `f64` as a NULL
            // `real` (float4) to PostgreSQL, and a cached statement keeps
            // the parameter types of its first execution: after a NULL,
            // every later `f64` in that place is refused ("incorrect
            // binary data format"). Without the statement cache each query
            // is prepared with the types of its own arguments.
            Database::Postgres(url) if url.contains("statement-cache-capacity=") => Ok(url.clone()),
            Database::Postgres(url) => {
                let separator = if url.contains('?') { '&' } else { '?' };
                Ok(format!("{url}{separator}statement-cache-capacity=0"))
            }
            Database::Sqlite(path) => {
                const URL_SYNTAX: &AsciiSet = &CONTROLS.add(b'%').add(b'?').add(b'#');
                let text = path
                    .to_str()
                    .ok_or_else(|| format!("the database path {} is not UTF-8", path.display()))?;
                Ok(format!("sqlite://{}?mode=rwc", utf8_percent_encode(text, URL_SYNTAX)))
            }
        }
    }
}

impl From<PathBuf> for Database {
    fn from(path: PathBuf) -> Self {
        Database::Sqlite(path)
    }
}

impl From<&Path> for Database {
    fn from(path: &Path) -> Self {
        Database::Sqlite(path.to_path_buf())
    }
}

impl FromStr for Database {
    type Err = std::convert::Infallible;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Ok(Database::parse(text))
    }
}

/// A path as itself; a PostgreSQL URL without its password (for logs and
/// error messages).
impl fmt::Display for Database {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Database::Sqlite(path) => write!(f, "{}", path.display()),
            Database::Postgres(url) => match url::Url::parse(url) {
                Ok(mut parsed) if parsed.password().is_some() => {
                    let _ = parsed.set_password(Some("***"));
                    write!(f, "{parsed}")
                }
                Ok(parsed) => write!(f, "{parsed}"),
                Err(_) => write!(f, "postgres://(unparseable URL)"),
            },
        }
    }
}

impl fmt::Debug for Database {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Database({self})")
    }
}

/// The SQL that differs between the two databases.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Dialect {
    Sqlite,
    Postgres,
}

impl Dialect {
    /// Now, as the one timestamp text of every table
    /// (`2026-12-17T12:00:00.000Z`, UTC, milliseconds).
    pub(super) fn now(self) -> &'static str {
        match self {
            Dialect::Sqlite => "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
            Dialect::Postgres => "to_char(clock_timestamp() AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"')",
        }
    }

    /// Now minus the whole number of seconds bound as `$1`, in the same
    /// format.
    pub(super) fn ago(self) -> &'static str {
        match self {
            Dialect::Sqlite => "strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-' || $1 || ' seconds')",
            Dialect::Postgres => {
                "to_char((clock_timestamp() - make_interval(secs => $1::double precision)) AT TIME ZONE 'UTC', \
                 'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"')"
            }
        }
    }

    /// The column of `jobs` that orders rows by insertion (ties of
    /// `created_at`).
    pub(super) fn insertion_order(self) -> &'static str {
        match self {
            Dialect::Sqlite => "rowid",
            Dialect::Postgres => "seq",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_and_paths_name_their_database() {
        assert_eq!(
            Database::parse("postgres://u:secret@localhost:5432/gaitd"),
            Database::Postgres("postgres://u:secret@localhost:5432/gaitd".into())
        );
        assert_eq!(
            Database::parse("postgresql://localhost/gaitd").dialect(),
            Dialect::Postgres
        );
        assert_eq!(
            Database::parse("sqlite:///tmp/a.db"),
            Database::Sqlite("/tmp/a.db".into())
        );
        assert_eq!(Database::parse("sqlite:a.db"), Database::Sqlite("a.db".into()));
        assert_eq!(Database::parse("gaitd.db"), Database::Sqlite("gaitd.db".into()));
        assert_eq!(
            Database::parse("postgres://u:secret@localhost/gaitd").to_string(),
            "postgres://u:***@localhost/gaitd"
        );
        assert_eq!(
            Database::parse("postgres://localhost/gaitd").url().unwrap(),
            "postgres://localhost/gaitd?statement-cache-capacity=0"
        );
        assert_eq!(
            Database::parse("postgres://localhost/gaitd?sslmode=disable")
                .url()
                .unwrap(),
            "postgres://localhost/gaitd?sslmode=disable&statement-cache-capacity=0"
        );
        assert_eq!(
            Database::Sqlite("/tmp/a?b%c#d.db".into()).url().unwrap(),
            "sqlite:///tmp/a%3Fb%25c%23d.db?mode=rwc"
        );
    }
}

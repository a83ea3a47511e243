//! Bearer tokens for robots and login sessions: random, shown once, stored only as a hash.
//!
//! A robot token is `cbr_<robot id>_<secret>`: the id finds the robot's row, the secret is
//! checked in constant time against the stored SHA-256 (the secret has 256 random bits, so a
//! fast hash is right here; passwords, which people choose, get argon2id elsewhere).

use axum::http::{header, HeaderMap};
use rand::RngCore;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// The cookie that carries a caregiver's login session token (HttpOnly, SameSite=Strict).
pub const SESSION_COOKIE: &str = "carebridge_session";

/// The login session token of a request: `Authorization: Bearer` first, then the cookie.
pub fn session_token(headers: &HeaderMap) -> Option<String> {
    if let Some(v) = headers.get(header::AUTHORIZATION) {
        let v = v.to_str().ok()?;
        return v.strip_prefix("Bearer ").map(|t| t.trim().to_string());
    }
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == SESSION_COOKIE)
        .map(|(_, v)| v.to_string())
}

/// A new random secret, hex-encoded (32 bytes from the OS's generator).
pub fn random_secret() -> String {
    let mut bytes = [0u8; 32];
    rand::rngs::OsRng.fill_bytes(&mut bytes);
    hex::encode(bytes)
}

/// The stored form of a secret.
pub fn hash_secret(secret: &str) -> String {
    hex::encode(Sha256::digest(secret.as_bytes()))
}

/// Whether a presented secret matches a stored hash, in constant time.
pub fn secret_matches(secret: &str, stored_hash: &str) -> bool {
    let presented = hash_secret(secret);
    presented.as_bytes().ct_eq(stored_hash.as_bytes()).into()
}

/// A new token for a robot, and the hash to store.
pub fn new_robot_token(robot_id: i64) -> (String, String) {
    let secret = random_secret();
    let hash = hash_secret(&secret);
    (format!("cbr_{robot_id}_{secret}"), hash)
}

/// Splits a robot token into the robot id and the secret; `None` if it is not one.
pub fn parse_robot_token(token: &str) -> Option<(i64, &str)> {
    let rest = token.strip_prefix("cbr_")?;
    let (id, secret) = rest.split_once('_')?;
    let id = id.parse().ok()?;
    (!secret.is_empty()).then_some((id, secret))
}

/// An argon2id hash of a password (PHC string, with its own random salt).
pub fn hash_password(password: &str) -> Result<String, String> {
    use argon2::password_hash::{PasswordHasher, SaltString};
    let salt = SaltString::generate(&mut argon2::password_hash::rand_core::OsRng);
    argon2::Argon2::default()
        .hash_password(password.as_bytes(), &salt)
        .map(|h| h.to_string())
        .map_err(|e| e.to_string())
}

/// Whether a password matches an argon2id hash (false for a malformed hash).
pub fn verify_password(password: &str, hash: &str) -> bool {
    use argon2::password_hash::{PasswordHash, PasswordVerifier};
    PasswordHash::new(hash)
        .map(|h| {
            argon2::Argon2::default()
                .verify_password(password.as_bytes(), &h)
                .is_ok()
        })
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    #[test]
    fn passwords_verify_only_against_their_own_hash() {
        let h = hash_password("correct horse").unwrap();
        assert!(h.starts_with("$argon2id$"), "{h}");
        assert!(verify_password("correct horse", &h));
        assert!(!verify_password("correct horsE", &h));
        assert!(!verify_password("correct horse", "not a hash"));
        assert_ne!(h, hash_password("correct horse").unwrap(), "salted");
    }

    use super::*;

    #[test]
    fn a_token_round_trips_and_only_its_own_secret_matches() {
        let (token, hash) = new_robot_token(42);
        let (id, secret) = parse_robot_token(&token).unwrap();
        assert_eq!(id, 42);
        assert!(secret_matches(secret, &hash));
        assert!(!secret_matches(&format!("{secret}0"), &hash));
        let (other, _) = new_robot_token(42);
        assert_ne!(token, other, "tokens are random");
        for bad in [
            "",
            "cbr_",
            "cbr_x_abc",
            "cbr_42_",
            "Bearer cbr_1_a",
            "cbr42abc",
        ] {
            assert!(parse_robot_token(bad).is_none(), "{bad}");
        }
    }
}

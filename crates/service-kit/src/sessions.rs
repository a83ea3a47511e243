//! Who a request is: the caregiver of its login session token (bearer header or the
//! dashboard's cookie), the one check the portal and the relay share.

use crate::error::ServiceKitError;
use crate::{now_ms, tokens};
use axum::http::HeaderMap;
use carebridge_proto::rest::Caregiver;
use carebridge_store::Store;

/// The caregiver of the request's live login session, and the token's hash (to recheck or end
/// the session later); [`ServiceKitError::NotLoggedIn`] or [`ServiceKitError::SessionEnded`]
/// otherwise.
pub async fn session_caregiver(
    store: &dyn Store,
    headers: &HeaderMap,
) -> Result<(Caregiver, String), ServiceKitError> {
    let token = tokens::session_token(headers).ok_or(ServiceKitError::NotLoggedIn)?;
    let hash = tokens::hash_secret(&token);
    match store.login_session(&hash, now_ms()).await? {
        Some(caregiver) => Ok((caregiver, hash)),
        None => Err(ServiceKitError::SessionEnded),
    }
}

# The settings every role shares, as CAREBRIDGE_* variables (defaults, then a TOML file, then
# these; README "Configuration"). Secrets are not here: the database URL comes from the Secret
# `carebridge-database` (key `url`), the gateway's host key from `carebridge-gateway-host-key`.
apiVersion: v1
kind: ConfigMap
metadata:
  name: carebridge-settings
data:
  CAREBRIDGE_HTTP__LISTEN: "0.0.0.0:8080"
  CAREBRIDGE_LOG__FORMAT: json
  CAREBRIDGE_DATABASE_MAX_CONNECTIONS: "16"
  # roles wait for the database and the migrate Job instead of crash-looping
  CAREBRIDGE_DATABASE_WAIT_S: "120"
  RUST_LOG: info

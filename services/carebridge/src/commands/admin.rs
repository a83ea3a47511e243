//! `carebridge admin ...`: the admin operations for an operator with shell access, on the
//! store the settings name. The same checks as the admin API (`carebridge_portal::admin::actions`); the
//! audit log names the actor `admin-cli`.

use crate::models;
use anyhow::{bail, Context, Result};
use carebridge_portal::admin::actions;
use carebridge_proto::rest::{NewCaregiverRequest, NewRobotRequest, Role, SpeedLimits};
use carebridge_service_kit::now_ms;
use carebridge_store::{AuditActor, AuditEntry, RobotRecord, Store};
use clap::Subcommand;
use std::io::BufRead;
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum AdminCommand {
    /// Persons who live with robots.
    Person {
        #[command(subcommand)]
        command: PersonCommand,
    },
    /// Caregiver and admin accounts.
    Caregiver {
        #[command(subcommand)]
        command: CaregiverCommand,
    },
    /// Let a caregiver see a person.
    Assign { username: String, person_id: i64 },
    /// Stop a caregiver seeing a person.
    Unassign { username: String, person_id: i64 },
    /// Robots, their tokens and SSH keys.
    Robot {
        #[command(subcommand)]
        command: RobotAdminCommand,
    },
    /// The model registry.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// The latest audit log entries, newest first.
    Audit {
        #[arg(long, default_value_t = 50)]
        limit: i64,
    },
}

#[derive(Debug, Subcommand)]
pub enum PersonCommand {
    Add { name: String },
    List,
}

#[derive(Debug, Subcommand)]
pub enum CaregiverCommand {
    /// Create an account; the password is read from the first line of standard input.
    Add {
        username: String,
        #[arg(long)]
        display_name: String,
        /// An admin account (manages everything) instead of a caregiver.
        #[arg(long)]
        admin: bool,
    },
    List,
}

#[derive(Debug, Subcommand)]
pub enum RobotAdminCommand {
    /// Create a robot and print its token, this once.
    Add {
        name: String,
        #[arg(long)]
        person: Option<i64>,
        /// A port it may forward through the gateway (repeat for more).
        #[arg(long = "port")]
        ports: Vec<u16>,
    },
    List,
    /// A new token (printed once); the old one stops working.
    RotateToken {
        name: String,
    },
    /// The token stops working and a live stream closes.
    Revoke {
        name: String,
    },
    /// Set the ports it may forward.
    Ports {
        name: String,
        ports: Vec<u16>,
    },
    /// Set the speeds teleoperation commands are clamped to.
    SpeedLimits {
        name: String,
        /// Largest forward or backward speed, m/s.
        #[arg(long)]
        linear: f64,
        /// Largest turning rate, rad/s.
        #[arg(long)]
        angular: f64,
    },
    /// Register an SSH public key: a `.pub` file, or `-` for standard input.
    AddKey {
        name: String,
        key: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Store a model file (written by `carebridge train`) in the registry.
    Push {
        file: PathBuf,
        /// Make it the active model of its kind.
        #[arg(long)]
        activate: bool,
    },
    /// List the models in the registry.
    List,
    /// Make a stored version the active model of its kind.
    Activate { version: String },
}

async fn audit(store: &dyn Store, action: &str, target: String, detail: &str) -> Result<()> {
    store
        .audit(&AuditEntry::new(
            now_ms(),
            AuditActor::AdminCli,
            action,
            target,
            detail,
        ))
        .await?;
    Ok(())
}

async fn robot_named(store: &dyn Store, name: &str) -> Result<RobotRecord> {
    store
        .robot_by_name(name)
        .await?
        .with_context(|| format!("no robot named {name:?} (see `carebridge admin robot list`)"))
}

fn first_line_of_stdin(what: &str) -> Result<String> {
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .with_context(|| format!("reading the {what} from standard input"))?;
    let line = line.trim_end_matches(['\r', '\n']).to_string();
    if line.is_empty() {
        bail!("no {what} on standard input");
    }
    Ok(line)
}

pub async fn run(store: &dyn Store, command: AdminCommand, online_window_s: u64) -> Result<()> {
    match command {
        AdminCommand::Person { command } => match command {
            PersonCommand::Add { name } => {
                let p = actions::create_person(store, &name).await?;
                audit(store, "person_created", format!("person:{}", p.id), "").await?;
                println!("person {} {:?}", p.id, p.name);
            }
            PersonCommand::List => {
                for p in store.persons().await? {
                    println!("{:>6}  {}", p.id, p.name);
                }
            }
        },
        AdminCommand::Caregiver { command } => match command {
            CaregiverCommand::Add {
                username,
                display_name,
                admin,
            } => {
                let password = first_line_of_stdin("password")?;
                let req = NewCaregiverRequest {
                    username,
                    display_name,
                    password,
                    role: if admin { Role::Admin } else { Role::Caregiver },
                };
                let c = actions::create_caregiver(store, &req).await?;
                audit(
                    store,
                    "caregiver_created",
                    format!("caregiver:{}", c.username),
                    "",
                )
                .await?;
                println!("{:?} {} {}", c.role, c.id, c.username);
            }
            CaregiverCommand::List => {
                for c in store.caregivers().await? {
                    println!(
                        "{:>6}  {:<24} {:<10} {}",
                        c.id,
                        c.username,
                        format!("{:?}", c.role).to_lowercase(),
                        c.display_name
                    );
                }
            }
        },
        AdminCommand::Assign {
            username,
            person_id,
        } => {
            let c = caregiver_named(store, &username).await?;
            store.assign(c, person_id).await?;
            audit(
                store,
                "assigned",
                format!("caregiver:{c}"),
                &format!("person:{person_id}"),
            )
            .await?;
            println!("{username} now looks after person {person_id}");
        }
        AdminCommand::Unassign {
            username,
            person_id,
        } => {
            let c = caregiver_named(store, &username).await?;
            store.unassign(c, person_id).await?;
            audit(
                store,
                "unassigned",
                format!("caregiver:{c}"),
                &format!("person:{person_id}"),
            )
            .await?;
            println!("{username} no longer looks after person {person_id}");
        }
        AdminCommand::Robot { command } => robot(store, command, online_window_s).await?,
        AdminCommand::Model { command } => match command {
            ModelCommand::Push { file, activate } => models::push(store, &file, activate).await?,
            ModelCommand::List => models::list(store).await?,
            ModelCommand::Activate { version } => models::activate(store, &version).await?,
        },
        AdminCommand::Audit { limit } => {
            for e in store.audit_log(limit.clamp(1, 10_000)).await? {
                println!(
                    "{}  {:<24} {:<22} {:<28} {} {}",
                    e.at,
                    e.actor,
                    e.action,
                    e.target,
                    e.detail,
                    e.source.unwrap_or_default()
                );
            }
        }
    }
    Ok(())
}

async fn caregiver_named(store: &dyn Store, username: &str) -> Result<i64> {
    Ok(store
        .caregiver_by_username(username)
        .await?
        .with_context(|| {
            format!("no account {username:?} (see `carebridge admin caregiver list`)")
        })?
        .caregiver
        .id)
}

async fn robot(store: &dyn Store, command: RobotAdminCommand, online_window_s: u64) -> Result<()> {
    match command {
        RobotAdminCommand::Add {
            name,
            person,
            ports,
        } => {
            let req = NewRobotRequest {
                name,
                person_id: person,
                allowed_ports: ports,
            };
            let t = actions::create_robot(store, &req).await?;
            audit(
                store,
                "robot_created",
                format!("robot:{}", t.robot.name),
                "",
            )
            .await?;
            println!("robot {} {}", t.robot.id, t.robot.name);
            println!("token (shown this once; the robot sends it as `Authorization: Bearer`):");
            println!("{}", t.token);
        }
        RobotAdminCommand::List => {
            let online = actions::online_robot_ids(store, online_window_s).await?;
            for r in store.robots().await? {
                let r = actions::robot_view(r, &online);
                // a camera the recognizer turns level: the robot should be set up to level it
                let camera = r
                    .camera
                    .filter(|c| c.turned)
                    .map(|c| format!("  camera {:.0}° off level, levelled", c.tilt_deg))
                    .unwrap_or_default();
                println!(
                    "{:>6}  {:<24} person {:<6} ports {:?}{}{}{camera}",
                    r.id,
                    r.name,
                    r.person_id
                        .map(|p| p.to_string())
                        .unwrap_or_else(|| "-".into()),
                    r.allowed_ports,
                    if r.online { "  online" } else { "" },
                    if r.revoked { "  REVOKED" } else { "" }
                );
            }
        }
        RobotAdminCommand::RotateToken { name } => {
            let r = robot_named(store, &name).await?;
            let t = actions::rotate_token(store, r.robot.id).await?;
            audit(store, "robot_token_rotated", format!("robot:{name}"), "").await?;
            println!("new token for {name} (shown this once; the old one no longer works):");
            println!("{}", t.token);
        }
        RobotAdminCommand::Revoke { name } => {
            let r = robot_named(store, &name).await?;
            store.revoke_robot(r.robot.id).await?;
            audit(store, "robot_revoked", format!("robot:{name}"), "").await?;
            println!("revoked {name}");
        }
        RobotAdminCommand::SpeedLimits {
            name,
            linear,
            angular,
        } => {
            let r = robot_named(store, &name).await?;
            let limits = SpeedLimits {
                linear_mps: linear,
                angular_rps: angular,
            };
            if let Some(problem) = limits.problem() {
                bail!("{problem}");
            }
            store.set_speed_limits(r.robot.id, &limits).await?;
            let detail = format!("{linear} m/s, {angular} rad/s");
            audit(
                store,
                "robot_speed_limits_set",
                format!("robot:{name}"),
                &detail,
            )
            .await?;
            println!("{name} is driven at most {detail}");
        }
        RobotAdminCommand::Ports { name, ports } => {
            let r = robot_named(store, &name).await?;
            actions::check_ports(&ports)?;
            store.set_allowed_ports(r.robot.id, &ports).await?;
            audit(
                store,
                "robot_ports_set",
                format!("robot:{name}"),
                &format!("{ports:?}"),
            )
            .await?;
            println!("{name} may forward {ports:?}");
        }
        RobotAdminCommand::AddKey { name, key } => {
            let r = robot_named(store, &name).await?;
            let line = if key.as_os_str() == "-" {
                first_line_of_stdin("public key")?
            } else {
                std::fs::read_to_string(&key)
                    .with_context(|| format!("cannot read {}", key.display()))?
            };
            let k = actions::add_robot_key(store, r.robot.id, &line).await?;
            audit(
                store,
                "robot_key_added",
                format!("robot:{name}"),
                &k.fingerprint,
            )
            .await?;
            println!("added key {} for {name}", k.fingerprint);
        }
    }
    Ok(())
}

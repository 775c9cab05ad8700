//! The Kubernetes manifests (deploy/k8s) and the image definition (deploy/Dockerfile),
//! checked without a cluster or a registry (issue 14): `kubectl kustomize` renders the
//! base and the GPU overlay offline, and every container they describe must start one
//! of our binaries with flags that binary has, a config file that is in the ConfigMap
//! and parses as that role's config, and ports that match what the process listens on.
//! The ConfigMap's role files must be what `deadend-fleet render-pod-roles` writes
//! from deploy/k8s/fleet.toml today, and the replica counts what that file says.

use deadend_fleet::config::FleetConfig;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

/// `kubectl kustomize DIR`, as YAML documents; `None` when kubectl is missing.
fn kustomize(dir: &Path) -> Option<Vec<Value>> {
    let out = Command::new("kubectl")
        .arg("kustomize")
        .arg(dir)
        .output()
        .ok()?;
    assert!(
        out.status.success(),
        "kubectl kustomize {}: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    Some(
        serde_yaml_ng::Deserializer::from_str(&text)
            .map(|d| serde::Deserialize::deserialize(d).unwrap())
            .collect(),
    )
}

fn s(v: &Value) -> &str {
    v.as_str().unwrap_or("")
}

/// The long flags a binary's `--help` lists (`deadend-learner train --help` for it).
fn flags_of(binary: &str) -> Vec<String> {
    let mut cmd = Command::new(bin_dir().join(binary));
    match binary {
        "deadend-learner" => {
            cmd.arg("train");
        }
        "deadend-eval" => {
            cmd.arg("watch");
        }
        _ => {}
    }
    let out = cmd.arg("--help").output().unwrap_or_else(|e| {
        panic!("{binary} --help: {e} (run the whole workspace's tests: they build every binary)")
    });
    assert!(out.status.success(), "{binary} --help failed");
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter_map(|w| w.strip_prefix("--"))
        .map(|w| {
            w.trim_end_matches(|c: char| !c.is_alphanumeric() && c != '-')
                .split(['=', '<', ' '])
                .next()
                .unwrap()
                .to_string()
        })
        .collect()
}

/// Parses a role file as the config of the binary that reads it.
fn parses_as_role_config(binary: &str, text: &str) -> Result<(), String> {
    use deadend_common::config::*;
    fn as_<T: serde::de::DeserializeOwned>(t: &str) -> Result<(), String> {
        toml::from_str::<T>(t)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
    match binary {
        "deadend-router" => as_::<router::RouterConfig>(text),
        "deadend-replay" => as_::<replay::ServiceConfig>(text),
        "deadend-learner" => as_::<learner::LearnerConfig>(text),
        "deadend-coordinator" => as_::<coordinator::CoordinatorConfig>(text),
        "deadend-actor" => as_::<actor::ActorConfig>(text),
        "deadend-eval" => as_::<evaluator::WatchSettings>(text),
        other => Err(format!("no role config known for {other}")),
    }
}

/// The port at the end of `tcp/HOST:PORT` or `HOST:PORT`.
fn port_of(addr: &str) -> Option<u64> {
    addr.rsplit(':').next()?.parse().ok()
}

struct Checked {
    containers: usize,
    replicas: BTreeMap<String, u64>,
}

fn check_manifests(docs: &[Value], dockerfile: &str) -> Checked {
    let config_map = docs
        .iter()
        .find(|d| s(&d["kind"]) == "ConfigMap")
        .expect("a ConfigMap of role files");
    let cm_name = s(&config_map["metadata"]["name"]).to_string();
    let files = config_map["data"].as_mapping().expect("ConfigMap data");
    let services: Vec<&Value> = docs.iter().filter(|d| s(&d["kind"]) == "Service").collect();
    let mut checked = Checked {
        containers: 0,
        replicas: BTreeMap::new(),
    };
    for d in docs {
        let kind = s(&d["kind"]);
        if kind != "Deployment" && kind != "StatefulSet" {
            continue;
        }
        let name = s(&d["metadata"]["name"]).to_string();
        checked
            .replicas
            .insert(name.clone(), d["spec"]["replicas"].as_u64().unwrap_or(1));
        let pod = &d["spec"]["template"]["spec"];
        // The ConfigMap the pod mounts is the generated one (kustomize renames it with
        // a hash and rewrites the references).
        assert!(
            pod["volumes"]
                .as_sequence()
                .unwrap()
                .iter()
                .any(|v| s(&v["configMap"]["name"]) == cm_name),
            "{name} does not mount {cm_name}"
        );
        let annotations = &d["spec"]["template"]["metadata"]["annotations"];
        assert_eq!(s(&annotations["prometheus.io/scrape"]), "true", "{name}");
        for c in pod["containers"].as_sequence().unwrap() {
            checked.containers += 1;
            let image = s(&c["image"]);
            let program = s(&c["command"][0]);
            let binary = program
                .strip_prefix("/usr/local/bin/")
                .unwrap_or_else(|| panic!("{name}: {program} is not one of ours"));
            assert!(
                bin_dir().join(binary).exists(),
                "{name}: {binary} is not a binary this workspace builds"
            );
            // The image's target copies that binary.
            let target = if image.starts_with("deadend-learner") {
                "learner"
            } else {
                "roles"
            };
            let stage = dockerfile
                .split("\nFROM ")
                .find(|st| {
                    st.lines()
                        .next()
                        .is_some_and(|l| l.ends_with(&format!("AS {target}")))
                })
                .unwrap_or_else(|| panic!("Dockerfile has no {target} target"));
            assert!(
                stage.contains(&format!("/usr/local/bin/{binary}")),
                "{name}: the {target} image does not carry {binary}"
            );
            let known = flags_of(binary);
            let args: Vec<&str> = c["args"]
                .as_sequence()
                .map(|a| a.iter().map(s).collect())
                .unwrap_or_default();
            let mut flag = BTreeMap::new();
            for a in &args {
                let Some(rest) = a.strip_prefix("--") else {
                    assert!(
                        ["train", "watch"].contains(a),
                        "{name}: positional argument {a}"
                    );
                    continue;
                };
                let (k, v) = rest.split_once('=').unwrap_or((rest, ""));
                assert!(
                    known.iter().any(|f| f == k),
                    "{name}: {binary} has no flag --{k} (it has {known:?})"
                );
                flag.insert(k.to_string(), v.to_string());
            }
            // The config file is in the ConfigMap and parses as this role's config.
            let config = flag
                .get("config")
                .unwrap_or_else(|| panic!("{name}: no --config"));
            let file = config
                .strip_prefix("/etc/deadend/")
                .unwrap_or_else(|| panic!("{name}: config {config} is not in the mount"));
            let text = files
                .get(file)
                .and_then(Value::as_str)
                .unwrap_or_else(|| panic!("{name}: {file} is not in the ConfigMap"));
            parses_as_role_config(binary, text).unwrap_or_else(|e| panic!("{name}: {file}: {e}"));
            // Every env var an argument uses is defined.
            let env: Vec<&str> = c["env"]
                .as_sequence()
                .map(|e| e.iter().map(|v| s(&v["name"])).collect())
                .unwrap_or_default();
            for a in &args {
                for var in a.split("$(").skip(1) {
                    let var = var.split(')').next().unwrap();
                    assert!(env.contains(&var), "{name}: $({var}) is not defined");
                }
            }
            // Ports: what the process listens on is what the container declares.
            let ports: BTreeMap<&str, u64> = c["ports"]
                .as_sequence()
                .unwrap()
                .iter()
                .map(|p| (s(&p["name"]), p["containerPort"].as_u64().unwrap()))
                .collect();
            let metrics = flag
                .get("metrics-addr")
                .unwrap_or_else(|| panic!("{name}: /metrics must bind the pod address"));
            assert!(metrics.starts_with("$(POD_IP):"), "{name}: {metrics}");
            assert_eq!(port_of(metrics), ports.get("metrics").copied(), "{name}");
            assert_eq!(
                s(&annotations["prometheus.io/port"]),
                ports["metrics"].to_string(),
                "{name}"
            );
            if binary == "deadend-router" {
                let listen = &flag["listen"];
                assert_eq!(port_of(listen), ports.get("zenoh").copied(), "{name}");
            }
            // Everyone else connects to the router's Service, at its port.
            let parsed: toml::Table = toml::from_str(text).unwrap();
            let transport = parsed
                .get("transport")
                .or_else(|| parsed.get("pull"))
                .and_then(|t| t.get("zenoh"))
                .and_then(|z| z.get("connect"))
                .and_then(|c| c.as_array())
                .and_then(|c| c.first())
                .and_then(|c| c.as_str());
            if binary != "deadend-router" {
                let endpoint = transport.unwrap_or_else(|| panic!("{name}: no zenoh connect"));
                let host = endpoint
                    .strip_prefix("tcp/")
                    .and_then(|e| e.split(':').next())
                    .unwrap();
                let svc = services
                    .iter()
                    .find(|v| s(&v["metadata"]["name"]) == host)
                    .unwrap_or_else(|| panic!("{name}: no Service {host}"));
                let port = svc["spec"]["ports"][0]["port"].as_u64();
                assert_eq!(port_of(endpoint), port, "{name}: {endpoint}");
            }
        }
    }
    // Every Service's targetPort is a port some matching container names.
    for svc in &services {
        let name = s(&svc["metadata"]["name"]);
        for p in svc["spec"]["ports"].as_sequence().unwrap() {
            let target = s(&p["targetPort"]);
            let found = docs.iter().any(|d| {
                let labels = &d["spec"]["template"]["metadata"]["labels"];
                svc["spec"]["selector"]
                    .as_mapping()
                    .unwrap()
                    .iter()
                    .all(|(k, v)| labels[s(k)] == *v)
                    && d["spec"]["template"]["spec"]["containers"]
                        .as_sequence()
                        .is_some_and(|cs| {
                            cs.iter().any(|c| {
                                c["ports"]
                                    .as_sequence()
                                    .is_some_and(|ps| ps.iter().any(|q| s(&q["name"]) == target))
                            })
                        })
            });
            assert!(found, "Service {name}: no pod names port {target}");
        }
    }
    checked
}

#[test]
fn the_kubernetes_manifests_start_our_binaries_with_flags_configs_and_ports_they_have() {
    let k8s = repo().join("deploy/k8s");
    let base = k8s.join("base");
    // The role files are what the fleet's own code writes from fleet.toml today.
    let fleet: FleetConfig =
        deadend_common::config::file::load(Some(&k8s.join("fleet.toml"))).unwrap();
    let fresh = tempfile::tempdir().unwrap();
    let written =
        deadend_fleet::role_specs::RoleSpecs::render_pod_roles(&fleet, fresh.path()).unwrap();
    assert_eq!(written.len(), 6);
    for p in &written {
        let name = p.file_name().unwrap();
        let committed = std::fs::read_to_string(base.join("config").join(name)).unwrap_or_default();
        assert_eq!(
            committed,
            std::fs::read_to_string(p).unwrap(),
            "deploy/k8s/base/config/{} is stale: run deadend-fleet \
             render-pod-roles deploy/k8s/base/config --config deploy/k8s/fleet.toml",
            name.to_string_lossy()
        );
    }
    let dockerfile = std::fs::read_to_string(repo().join("deploy/Dockerfile")).unwrap();
    // Every binary the images copy is one this workspace builds; every entrypoint one
    // of them.
    for line in dockerfile.lines() {
        if let Some(rest) = line.strip_prefix("COPY --from=build /src/target/release/") {
            let binary = rest.split_whitespace().next().unwrap();
            assert!(
                bin_dir().join(binary).exists(),
                "Dockerfile copies {binary}: not built"
            );
        }
        if let Some(rest) = line.strip_prefix("ENTRYPOINT [\"/usr/local/bin/") {
            let binary = rest.split('"').next().unwrap();
            assert!(
                bin_dir().join(binary).exists(),
                "ENTRYPOINT {binary}: not built"
            );
        }
    }
    let Some(base) = kustomize(&base) else {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(!ci, "CI=true and kubectl is missing");
        eprintln!("skipped the manifests: kubectl not found");
        return;
    };
    let checked = check_manifests(&base, &dockerfile);
    assert_eq!(
        checked.containers, 6,
        "router, shards, learner, coordinator, actors, evaluator"
    );
    assert_eq!(
        checked.replicas["deadend-replay"], fleet.shards.count as u64,
        "replay.yaml replicas = shards.count"
    );
    assert_eq!(
        checked.replicas["deadend-actor"], fleet.actors.count as u64,
        "actors.yaml replicas = actors.count"
    );
    // Shards and the learner keep their checkpoints on a volume of their own.
    for name in ["deadend-replay", "deadend-learner"] {
        let set = base
            .iter()
            .find(|d| s(&d["metadata"]["name"]) == name && s(&d["kind"]) == "StatefulSet")
            .unwrap();
        let claim = s(&set["spec"]["volumeClaimTemplates"][0]["metadata"]["name"]);
        let mounts = &set["spec"]["template"]["spec"]["containers"][0]["volumeMounts"];
        assert!(
            mounts
                .as_sequence()
                .unwrap()
                .iter()
                .any(|m| s(&m["name"]) == claim && s(&m["mountPath"]) == "/data"),
            "{name}: its volume is not mounted at /data"
        );
    }
    // The GPU overlay: the same fleet, the learner with a GPU and the CUDA image.
    let gpu = kustomize(&k8s.join("overlays/gpu")).unwrap();
    check_manifests(&gpu, &dockerfile);
    let learner = gpu
        .iter()
        .find(|d| s(&d["metadata"]["name"]) == "deadend-learner" && s(&d["kind"]) == "StatefulSet")
        .unwrap();
    let c = &learner["spec"]["template"]["spec"]["containers"][0];
    assert_eq!(c["resources"]["limits"]["nvidia.com/gpu"].as_u64(), Some(1));
    assert!(s(&c["image"]).ends_with(":cuda"), "{}", s(&c["image"]));
}

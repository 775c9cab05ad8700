//! Serves a Prometheus registry as text on `GET /metrics` from a background thread.
//! Binds 127.0.0.1 unless the caller names another address.

use std::net::SocketAddr;
use std::sync::Arc;
use std::thread::JoinHandle;

/// Default bind address: loopback, port chosen by the OS.
pub use crate::config::DEFAULT_METRICS_ADDR;

#[derive(Debug, thiserror::Error)]
#[error("cannot serve metrics on {addr}: {detail}")]
pub struct MetricsError {
    pub addr: String,
    pub detail: String,
}

/// A running `/metrics` endpoint; stops when dropped.
pub struct MetricsServer {
    addr: SocketAddr,
    server: Arc<tiny_http::Server>,
    thread: Option<JoinHandle<()>>,
}

impl MetricsServer {
    /// Starts serving `registry` on `addr` (for example `127.0.0.1:9100`).
    pub fn start(addr: &str, registry: prometheus::Registry) -> Result<Self, MetricsError> {
        let fail = |detail: String| MetricsError {
            addr: addr.to_string(),
            detail,
        };
        let server = tiny_http::Server::http(addr).map_err(|e| fail(e.to_string()))?;
        let bound = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| fail("not an IP address".into()))?;
        let server = Arc::new(server);
        let worker = Arc::clone(&server);
        let thread = std::thread::Builder::new()
            .name("metrics-http".into())
            .spawn(move || {
                for request in worker.incoming_requests() {
                    let response = if request.url() == "/metrics" {
                        let mut body = Vec::new();
                        let encoder = prometheus::TextEncoder::new();
                        let _ =
                            prometheus::Encoder::encode(&encoder, &registry.gather(), &mut body);
                        let header = tiny_http::Header::from_bytes(
                            "Content-Type",
                            "text/plain; version=0.0.4",
                        )
                        .expect("static header");
                        tiny_http::Response::from_data(body).with_header(header)
                    } else {
                        tiny_http::Response::from_data(b"only /metrics here\n".to_vec())
                            .with_status_code(404)
                    };
                    // A client that hangs up early is its own problem.
                    let _ = request.respond(response);
                }
            })
            .map_err(|e| fail(e.to_string()))?;
        Ok(Self {
            addr: bound,
            server,
            thread: Some(thread),
        })
    }

    /// The address actually bound (useful with port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for MetricsServer {
    fn drop(&mut self) {
        self.server.unblock();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Fetches `http://addr/metrics` with a plain blocking request (tests and tools).
pub fn scrape(addr: SocketAddr) -> std::io::Result<String> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect_timeout(&addr, std::time::Duration::from_secs(5))?;
    s.set_read_timeout(Some(std::time::Duration::from_secs(5)))?;
    write!(
        s,
        "GET /metrics HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )?;
    let mut out = String::new();
    s.read_to_string(&mut out)?;
    match out.split_once("\r\n\r\n") {
        Some((head, body)) if head.starts_with("HTTP/1.1 200") => Ok(body.to_string()),
        _ => Err(std::io::Error::other(format!(
            "unexpected response: {}",
            out.lines().next().unwrap_or("")
        ))),
    }
}

/// Prometheus text read once (by `prometheus-parse`; text it cannot read has no
/// samples), to ask for many series: counter, gauge and untyped samples by name and
/// labels.
pub struct MetricsText(Vec<prometheus_parse::Sample>);

impl MetricsText {
    pub fn parse(text: &str) -> Self {
        let scrape = prometheus_parse::Scrape::parse(text.lines().map(|l| Ok(l.to_string())));
        Self(scrape.map(|s| s.samples).unwrap_or_default())
    }

    /// The values of the samples of `name` whose labels include every `k="v"` pair of
    /// `labels` (comma-separated, may be empty).
    fn samples<'a>(&'a self, name: &'a str, labels: &str) -> impl Iterator<Item = f64> + 'a {
        use prometheus_parse::Value;
        let wanted: Vec<(String, String)> = labels
            .split(',')
            .filter_map(|kv| kv.split_once('='))
            .map(|(k, v)| (k.trim().to_string(), v.trim().trim_matches('"').to_string()))
            .collect();
        self.0.iter().filter_map(move |s| {
            let value = match s.value {
                Value::Counter(v) | Value::Gauge(v) | Value::Untyped(v) => v,
                _ => return None,
            };
            (s.metric == name
                && wanted
                    .iter()
                    .all(|(k, v)| s.labels.get(k) == Some(v.as_str())))
            .then_some(value)
        })
    }

    /// The first matching sample's value.
    pub fn value(&self, name: &str, labels: &str) -> Option<f64> {
        self.samples(name, labels).next()
    }

    /// The sum over every matching sample (0 when none matches).
    pub fn sum(&self, name: &str, labels: &str) -> f64 {
        self.samples(name, labels).sum()
    }
}

/// The value of the first sample of `name` whose labels include every `k="v"` pair of
/// `labels` (comma-separated, may be empty), from Prometheus text; for tests and tools.
pub fn metric_value(text: &str, name: &str, labels: &str) -> Option<f64> {
    MetricsText::parse(text).value(name, labels)
}

/// The sum over every sample of `name` that carries `labels` (0 when none does): a
/// counter summed over its label sets, as the fleet launcher reads its processes.
pub fn metric_sum(text: &str, name: &str, labels: &str) -> f64 {
    MetricsText::parse(text).sum(name, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serves_and_parses_a_registry() {
        let registry = prometheus::Registry::new();
        let c = prometheus::IntCounterVec::new(prometheus::Opts::new("x_total", "x"), &["reason"])
            .unwrap();
        registry.register(Box::new(c.clone())).unwrap();
        c.with_label_values(&["bad"]).inc_by(3);
        let server = MetricsServer::start(DEFAULT_METRICS_ADDR, registry).unwrap();
        assert!(server.addr().ip().is_loopback());
        let text = scrape(server.addr()).unwrap();
        assert_eq!(metric_value(&text, "x_total", "reason=\"bad\""), Some(3.0));
        assert_eq!(metric_value(&text, "x_total", "reason=\"good\""), None);
        assert_eq!(metric_value(&text, "y_total", ""), None);
    }

    #[test]
    fn sums_every_series_of_a_metric() {
        let text = "# HELP x y\nactor_episodes_total{actor=\"0\",tier=\"easy\",outcome=\"goal\"} 3\n\
                    actor_episodes_total{actor=\"0\",tier=\"hard\",outcome=\"crash\"} 4\n\
                    actor_episodes_totals 100\nactor_env_steps_total 7\n";
        assert_eq!(metric_sum(text, "actor_episodes_total", ""), 7.0);
        assert_eq!(metric_sum(text, "actor_env_steps_total", ""), 7.0);
        assert_eq!(metric_sum(text, "missing", ""), 0.0);
        assert_eq!(
            metric_sum(text, "actor_episodes_total", "tier=\"hard\""),
            4.0
        );
    }
}

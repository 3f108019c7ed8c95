//! `evologics://HOST:PORT`: where an EvoLogics modem's AT interface listens.

use std::fmt;
use std::str::FromStr;

/// The TCP port of the EvoLogics AT interface unless configured otherwise.
pub const DEFAULT_PORT: u16 = 9200;

/// The URL scheme.
pub const SCHEME: &str = "evologics://";

/// Where a modem's AT interface listens.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Endpoint {
    /// Host name or IP address (an IPv6 address without its brackets).
    pub host: String,
    /// TCP port.
    pub port: u16,
}

impl Endpoint {
    /// An endpoint from its parts.
    pub fn new(host: impl Into<String>, port: u16) -> Self {
        Endpoint { host: host.into(), port }
    }

    /// `host:port` as the socket layer takes it (IPv6 in brackets).
    pub fn socket_addr(&self) -> String {
        if self.host.contains(':') {
            format!("[{}]:{}", self.host, self.port)
        } else {
            format!("{}:{}", self.host, self.port)
        }
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{SCHEME}{}", self.socket_addr())
    }
}

/// Why a string is not an `evologics://HOST[:PORT]` URL; the message names the fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UrlError {
    /// Another scheme, or none.
    #[error(
        "\"{0}\" is not an EvoLogics modem URL: write evologics://HOST:PORT (e.g. evologics://192.168.0.209:9200; the port defaults to 9200)"
    )]
    Scheme(String),
    /// No host.
    #[error("\"{0}\" names no host: write evologics://HOST:PORT (e.g. evologics://192.168.0.209:9200)")]
    NoHost(String),
    /// The port is not a number in 1..=65535.
    #[error(
        "\"{url}\": port \"{port}\" is not a TCP port 1..=65535: write evologics://HOST:PORT, or leave the port out for 9200"
    )]
    Port {
        /// The URL.
        url: String,
        /// What stands for the port.
        port: String,
    },
    /// A path, query, user or other extra part.
    #[error("\"{url}\": \"{extra}\" is not allowed: an EvoLogics URL is only evologics://HOST:PORT")]
    Extra {
        /// The URL.
        url: String,
        /// The extra part.
        extra: String,
    },
}

impl FromStr for Endpoint {
    type Err = UrlError;

    fn from_str(url: &str) -> Result<Self, UrlError> {
        parse_url(url)
    }
}

/// Parses `evologics://HOST` or `evologics://HOST:PORT` (IPv6 as `evologics://[::1]:9200`).
pub fn parse_url(url: &str) -> Result<Endpoint, UrlError> {
    let rest = match url.get(..SCHEME.len()) {
        Some(s) if s.eq_ignore_ascii_case(SCHEME) => &url[SCHEME.len()..],
        _ => return Err(UrlError::Scheme(url.to_string())),
    };
    if let Some(i) = rest.find(['/', '?', '#', '@']) {
        let extra = &rest[i..];
        // A lone trailing slash is harmless.
        if extra != "/" {
            return Err(UrlError::Extra { url: url.to_string(), extra: extra.to_string() });
        }
    }
    let rest = rest.strip_suffix('/').unwrap_or(rest);
    let (host, port) = if let Some(v6) = rest.strip_prefix('[') {
        let Some((host, after)) = v6.split_once(']') else {
            return Err(UrlError::NoHost(url.to_string()));
        };
        match after {
            "" => (host, None),
            p => match p.strip_prefix(':') {
                Some(port) => (host, Some(port)),
                None => return Err(UrlError::Extra { url: url.to_string(), extra: p.to_string() }),
            },
        }
    } else {
        match rest.rsplit_once(':') {
            Some((host, port)) => (host, Some(port)),
            None => (rest, None),
        }
    };
    if host.is_empty() || host.contains(char::is_whitespace) || (host.contains(':') && !rest.starts_with('[')) {
        return Err(UrlError::NoHost(url.to_string()));
    }
    let port = match port {
        None => DEFAULT_PORT,
        Some(p) => match p.parse::<u16>() {
            Ok(n) if n > 0 => n,
            _ => return Err(UrlError::Port { url: url.to_string(), port: p.to_string() }),
        },
    };
    Ok(Endpoint::new(host, port))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_forms_parse() {
        assert_eq!(parse_url("evologics://192.168.0.209:9200"), Ok(Endpoint::new("192.168.0.209", 9200)));
        assert_eq!(parse_url("evologics://modem-a"), Ok(Endpoint::new("modem-a", 9200)));
        assert_eq!(parse_url("EVOLOGICS://modem-a:1234/"), Ok(Endpoint::new("modem-a", 1234)));
        assert_eq!(parse_url("evologics://[::1]:9201"), Ok(Endpoint::new("::1", 9201)));
        assert_eq!(parse_url("evologics://[::1]"), Ok(Endpoint::new("::1", 9200)));
        let e: Endpoint = "evologics://127.0.0.1:5".parse().unwrap_or_else(|_| Endpoint::new("", 0));
        assert_eq!(e.to_string(), "evologics://127.0.0.1:5");
        assert_eq!(Endpoint::new("::1", 9200).to_string(), "evologics://[::1]:9200");
    }

    #[test]
    fn anything_else_is_refused_with_the_fix() {
        for (url, want) in [
            ("tcp://10.0.0.1:9200", "write evologics://HOST:PORT"),
            ("10.0.0.1:9200", "write evologics://HOST:PORT"),
            ("evologics://", "names no host"),
            ("evologics://:9200", "names no host"),
            ("evologics://h:x", "port \"x\""),
            ("evologics://h:0", "port \"0\""),
            ("evologics://h:70000", "port \"70000\""),
            ("evologics://h:9200/at", "\"/at\" is not allowed"),
            ("evologics://user@h", "\"@h\" is not allowed"),
            ("evologics://::1", "names no host"),
        ] {
            let msg = parse_url(url).map(|e| e.to_string()).unwrap_or_else(|e| e.to_string());
            assert!(msg.contains(want), "{url}: {msg}");
        }
    }
}

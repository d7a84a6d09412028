//! The sensor's configuration page, `netftapi2.xml`: counts per force (`cfgcpf`) and per
//! torque (`cfgcpt`), and the units they are in (`scfgfu`, `scfgtu`). The Net F/T serves it
//! over HTTP on port 80; the simulator serves the same page.

use crate::rdt::CountsPerUnit;
use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// The most of a page that is read: the real page is some 3 kB.
pub const MAX_PAGE: usize = 256 * 1024;

/// The scaling from the text of `netftapi2.xml`. Refuses a page without both counts,
/// with counts that are not positive numbers, or whose units are not N and N·m (a sensor
/// configured in lbf would otherwise give forces 4.45 times too small, silently).
pub fn parse_page(xml: &str) -> Result<CountsPerUnit, String> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| format!("netftapi2.xml: {e}"))?;
    let field = |name: &str| doc.descendants().find(|n| n.has_tag_name(name)).and_then(|n| n.text()).map(str::trim);
    let number = |name: &str| -> Result<f64, String> {
        let t = field(name).ok_or_else(|| format!("netftapi2.xml: no <{name}> (expected the sensor's counts per unit)"))?;
        t.parse::<f64>().map_err(|_| format!("netftapi2.xml: <{name}> is {t:?}, expected a number"))
    };
    for (name, want) in [("scfgfu", &["N"][..]), ("scfgtu", &["Nm", "N-m", "N·m"][..])] {
        if let Some(u) = field(name) {
            if !want.contains(&u) {
                return Err(format!("netftapi2.xml: <{name}> is {u:?}: expected {} (configure the sensor in N and N·m)", want[0]));
            }
        }
    }
    CountsPerUnit::new(number("cfgcpf")?, number("cfgcpt")?).map_err(|e| format!("netftapi2.xml: {e}"))
}

/// The page's text for given counts (what the simulator serves), in the real page's form.
pub fn page_for(scale: &CountsPerUnit) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<netft>\n<cfgcpf>{}</cfgcpf>\n<cfgcpt>{}</cfgcpt>\n<scfgfu>N</scfgfu>\n<scfgtu>Nm</scfgtu>\n<runrate>7000</runrate>\n</netft>\n",
        scale.force, scale.torque
    )
}

/// Reads `http://ADDR/netftapi2.xml` (ADDR is `host` or `host:port`) and parses it,
/// within `timeout` for each of connecting, writing and reading.
pub fn fetch(addr: &str, timeout: Duration) -> Result<CountsPerUnit, String> {
    let with_port = if addr.contains(':') { addr.to_string() } else { format!("{addr}:80") };
    let target = with_port
        .to_socket_addrs()
        .map_err(|e| format!("the calibration page at {with_port}: {e}"))?
        .next()
        .ok_or_else(|| format!("the calibration page at {with_port}: no address"))?;
    let io = |e: std::io::Error| format!("the calibration page at http://{with_port}/netftapi2.xml: {e}");
    let mut s = TcpStream::connect_timeout(&target, timeout).map_err(io)?;
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    s.set_write_timeout(Some(timeout)).map_err(io)?;
    // HTTP/1.0: the server closes after the page, and sends no chunked encoding. The
    // request in one write: `write!` on the stream wrote it in three pieces, and a server
    // that answers the first and closes with the rest unread resets the connection
    let request = format!("GET /netftapi2.xml HTTP/1.0\r\nHost: {with_port}\r\n\r\n");
    s.write_all(request.as_bytes()).map_err(io)?;
    let mut body = Vec::new();
    s.take(MAX_PAGE as u64 + 1).read_to_end(&mut body).map_err(io)?;
    if body.len() > MAX_PAGE {
        return Err(format!("the calibration page at {with_port}: longer than {MAX_PAGE} bytes"));
    }
    let text = String::from_utf8_lossy(&body);
    let (head, page) = text.split_once("\r\n\r\n").ok_or_else(|| format!("the calibration page at {with_port}: not an HTTP answer"))?;
    let status = head.lines().next().unwrap_or("");
    if status.split_whitespace().nth(1) != Some("200") {
        return Err(format!("the calibration page at {with_port}: {status:?}, expected 200"));
    }
    parse_page(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_gives_the_counts_and_refuses_other_units() {
        let s = parse_page(&page_for(&CountsPerUnit { force: 1e6, torque: 2e6 })).unwrap();
        assert_eq!((s.force, s.torque), (1e6, 2e6));
        let lbf = page_for(&CountsPerUnit { force: 1e6, torque: 1e6 }).replace(">N<", ">lbf<");
        assert!(parse_page(&lbf).unwrap_err().contains("scfgfu"), "{lbf}");
        assert!(parse_page("<netft><cfgcpf>1</cfgcpf></netft>").unwrap_err().contains("cfgcpt"));
        assert!(parse_page("<netft><cfgcpf>x</cfgcpf><cfgcpt>1</cfgcpt></netft>").unwrap_err().contains("\"x\""));
        assert!(parse_page("<netft><cfgcpf>-1</cfgcpf><cfgcpt>1</cfgcpt></netft>").is_err());
        assert!(parse_page("<netft>").is_err());
    }
}

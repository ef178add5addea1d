//! An AF_PACKET capture for the tests that check what crosses an interface (needs the
//! namespace's CAP_NET_RAW, which `in_loopback_netns` gives).

// Each test binary that includes this module uses part of it.
#![allow(dead_code)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs `run` while a thread hands every frame seen on interface `name` (Ethernet header
/// first; loopback shows each datagram once per direction) to `inspect`, and returns what
/// `inspect` gathered into `state`.
pub fn frames_on<T: Send + 'static>(
    name: &str,
    mut state: T,
    mut inspect: impl FnMut(&mut T, &[u8]) + Send + 'static,
    run: impl FnOnce(),
) -> T {
    let ifname = std::ffi::CString::new(name).unwrap();
    let eth_p_all = (libc::ETH_P_ALL as u16).to_be();
    // SAFETY: plain socket calls on a socket this function owns and closes; the buffers are
    // local and sized as passed.
    unsafe {
        let fd = libc::socket(libc::AF_PACKET, libc::SOCK_RAW, i32::from(eth_p_all));
        assert!(fd >= 0, "AF_PACKET socket: {}", std::io::Error::last_os_error());
        let mut sll: libc::sockaddr_ll = std::mem::zeroed();
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = eth_p_all;
        sll.sll_ifindex = libc::if_nametoindex(ifname.as_ptr()) as i32;
        assert!(sll.sll_ifindex > 0, "no interface {name}");
        let bound = libc::bind(
            fd,
            (&raw const sll).cast::<libc::sockaddr>(),
            std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t,
        );
        assert_eq!(bound, 0, "bind: {}", std::io::Error::last_os_error());
        // A receive timeout, so that the thread sees `stop` on a quiet interface.
        let timeout = libc::timeval { tv_sec: 0, tv_usec: 50_000 };
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVTIMEO,
            (&raw const timeout).cast(),
            std::mem::size_of::<libc::timeval>() as libc::socklen_t,
        );
        let stop = Arc::new(AtomicBool::new(false));
        let reader = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut buf = vec![0u8; 65536];
                while !stop.load(Ordering::SeqCst) {
                    let n = libc::recv(fd, buf.as_mut_ptr().cast(), buf.len(), 0);
                    if n > 0 {
                        inspect(&mut state, &buf[..n as usize]);
                    }
                }
                libc::close(fd);
                state
            })
        };
        run();
        stop.store(true, Ordering::SeqCst);
        reader.join().unwrap()
    }
}

/// Whether an Ethernet frame carries a UDP datagram (IPv4 or IPv6).
pub fn is_udp(frame: &[u8]) -> bool {
    if frame.len() < 34 {
        return false;
    }
    match u16::from_be_bytes([frame[12], frame[13]]) {
        0x0800 => frame[14 + 9] == 17,
        0x86DD => frame[14 + 6] == 17,
        _ => false,
    }
}

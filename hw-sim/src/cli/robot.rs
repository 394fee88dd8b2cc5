//! `hw-sim robot`: a fake NAO on TCP that libqi clients accept, printing its commands.

use super::Failure;
use super::args::parse_speed;
use std::io::{self, Write};

/// Run a fake NAO that speaks qi messaging, as a real robot does on TCP 9559.
///
/// It serves the ServiceDirectory a libqi client asks for on connect and an ALMotion with
/// NAOqi's names and signatures (wakeUp, rest, robotIsWakeUp, setStiffnesses,
/// stiffnessInterpolation, angleInterpolation, angleInterpolationWithSpeed, setAngles,
/// getAngles, getLimits) over NAO V5's leg joints: blocking calls reply when the motion
/// would end, out-of-limit or malformed commands get an Error reply, and every command is
/// printed with its time. It listens only where `--listen` says; runs until stopped.
#[derive(Debug, Clone, clap::Args)]
pub struct RobotArgs {
    /// Where to listen: `tcp://127.0.0.1:PORT` (port 0 picks a free one; the address is
    /// printed on the first line).
    #[arg(long)]
    pub listen: String,
    /// Motion runs this many times faster than a real robot's.
    #[arg(long, default_value_t = 1.0, value_parser = parse_speed)]
    pub speed: f64,
    /// Stall after this many ALMotion calls: take calls, never answer (a hung robot).
    #[arg(long)]
    pub stall_after: Option<u64>,
}

/// `hw-sim robot`: serves a fake NAO until stopped, printing its commands.
pub fn run(args: &RobotArgs) -> Result<(), Failure> {
    let listen = &args.listen;
    let address = super::tcp_address("--listen", listen)?;
    let cannot_listen = || Failure::io(format!("cannot listen on {listen}"));
    let listener = std::net::TcpListener::bind(&address).map_err(cannot_listen())?;
    let endpoint = format!("tcp://{}", listener.local_addr().map_err(cannot_listen())?);
    println!("fake NAO listening on {endpoint}");
    let mut fake = hw_sim::nao::Robot::new(&endpoint, args.speed);
    fake.stall_after(args.stall_after);
    let robot = std::sync::Arc::new(std::sync::Mutex::new(fake));
    let printer = std::sync::Arc::clone(&robot);
    std::thread::spawn(move || {
        let mut shown = 0;
        loop {
            std::thread::sleep(std::time::Duration::from_millis(50));
            let robot = printer
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            for c in &robot.log()[shown..] {
                let verdict = c
                    .error
                    .as_deref()
                    .map_or("ok".to_owned(), |e| format!("refused: {e}"));
                println!("{:>10.3} s  {}  -> {verdict}", c.at_s, c.call);
            }
            shown = robot.log().len();
            let _ = io::stdout().flush();
        }
    });
    hw_sim::nao::serve(listener, robot);
    Ok(())
}

//! `contingency verify`: whether a session record is what its session wrote.

use crate::cli::output::OutputError;
use crate::session::verify::{Verification, verify};
use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// Check a session record: its files against every hash it holds, the manifest
/// (`manifest-sha256.txt`, written at every checkpoint and when the session closed), the
/// checkpoint's list (a crashed session's files as far as its last checkpoint trusts them) and
/// the tag manifest (`tagmanifest-sha256.txt`: the manifest's, `session.toml`'s and the
/// checkpoint's hashes); the totals of `session.toml` against the rows, every file read,
/// every capture decoded, the checkpoint against the rows it counts. A link, FIFO or device
/// in the record is a finding and is not opened. Prints the record's digest (the tag
/// manifest's SHA-256): the same as `run` printed when the session closed, unless every hash
/// in the record was remade.
///
/// Exits 0 when every check holds (notes, such as the rows a crash left after its last
/// checkpoint, are printed but do not count), 1 when something does not, naming each file
/// and what is wrong with it, 2 when the directory cannot be read at all.
#[derive(Debug, Clone, clap::Args)]
pub struct VerifyArgs {
    /// The session record's directory.
    pub session_dir: PathBuf,
    /// Print the findings as one JSON object (`verified`, `ended`, `findings`, `notes`,
    /// `digest`).
    #[arg(long)]
    pub json: bool,
}

/// Why `verify` could not say.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// No directory there.
    #[error("{0} is not a directory")]
    NotADirectory(PathBuf),
    /// What the command writes could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// `contingency verify`: the exit status.
pub fn exec(args: &VerifyArgs) -> ExitCode {
    match run(args, &mut io::stdout().lock()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => super::exit(Err::<(), _>(e), |e| match e {
            VerifyError::Output(e) => Some(e),
            VerifyError::NotADirectory(_) => None,
        }),
    }
}

/// Verifies and prints; whether the record verified.
pub fn run(args: &VerifyArgs, out: &mut impl Write) -> Result<bool, VerifyError> {
    if !args.session_dir.is_dir() {
        return Err(VerifyError::NotADirectory(args.session_dir.clone()));
    }
    let v = verify(&args.session_dir);
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &v).map_err(io::Error::from)?;
        writeln!(out)?;
    } else {
        print(out, &v)?;
    }
    out.flush()?;
    Ok(v.verified)
}

fn print(out: &mut impl Write, v: &Verification) -> io::Result<()> {
    let ended = v.ended.map_or("unreadable".into(), |e| e.to_string());
    let verdict = if v.verified {
        "verified".to_owned()
    } else {
        format!("NOT verified, {} findings", v.findings.len())
    };
    writeln!(out, "{}: {verdict} (ended {ended})", v.dir.display())?;
    for f in &v.findings {
        writeln!(out, "  {f}")?;
    }
    for n in &v.notes {
        writeln!(out, "  note: {n}")?;
    }
    if let Some(digest) = &v.digest {
        writeln!(
            out,
            "  digest: {digest} (as `run` printed when the session closed)"
        )?;
    }
    Ok(())
}

crate::cli::output::stdout_error!(VerifyError);

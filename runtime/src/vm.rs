//! Proposition programs: a straight-line bytecode over the state vector,
//! run on a fixed-depth stack of `f32`. Programs have no branches, so the
//! stack depth at every instruction is known statically: [`check`]
//! computes it (the compiler runs the same check before it emits a
//! program, and the blob parser again before the runtime uses one) and
//! [`run`] then cannot overflow or underflow.
//!
//! A program's result is a predicate value: the last instruction is usually
//! `CLIP1` (clip to [-1, 1], NaN → −1).

/// Deepest stack a program may use.
pub const MAX_STACK: usize = 16;

pub const CONST: u8 = 0x01;
pub const LOAD: u8 = 0x02;
pub const ADD: u8 = 0x03;
pub const SUB: u8 = 0x04;
pub const MUL: u8 = 0x05;
pub const DIV: u8 = 0x06;
pub const NEG: u8 = 0x07;
pub const MIN: u8 = 0x08;
pub const MAX: u8 = 0x09;
pub const ABS: u8 = 0x0A;
pub const SQRT: u8 = 0x0B;
pub const SPARSE: u8 = 0x0C;
pub const CLIP: u8 = 0x0D;
pub const DUP: u8 = 0x0E;
pub const CLIP1: u8 = 0x0F;

/// Why a program was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgramError {
    /// Unknown opcode at this byte offset.
    BadOpcode(usize),
    /// An operand runs past the end.
    Truncated(usize),
    /// Too few values on the stack at this offset.
    Underflow(usize),
    /// More than [`MAX_STACK`] values at this offset.
    Overflow(usize),
    /// A `LOAD` beyond the state vector at this offset.
    StateIndex(usize),
    /// The program does not leave exactly one value.
    Result,
}

/// (stack values popped, pushed, operand bytes) of an opcode.
fn arity(op: u8) -> Option<(usize, usize, usize)> {
    Some(match op {
        CONST => (0, 1, 4),
        LOAD => (0, 1, 2),
        ADD | SUB | MUL | DIV | MIN | MAX => (2, 1, 0),
        NEG | ABS | SQRT | SPARSE | CLIP1 => (1, 1, 0),
        CLIP => (3, 1, 0),
        DUP => (1, 2, 0),
        _ => return None,
    })
}

/// Validates a program for a state of `state_len` numbers; returns the
/// deepest stack it reaches.
pub fn check(program: &[u8], state_len: usize) -> Result<usize, ProgramError> {
    let (mut pc, mut depth, mut deepest) = (0usize, 0usize, 0usize);
    while let Some(&op) = program.get(pc) {
        let (pop, push, operand) = arity(op).ok_or(ProgramError::BadOpcode(pc))?;
        let end = pc
            .checked_add(1)
            .and_then(|p| p.checked_add(operand))
            .ok_or(ProgramError::Truncated(pc))?;
        if end > program.len() {
            return Err(ProgramError::Truncated(pc));
        }
        if op == LOAD {
            let lo = program.get(pc.saturating_add(1)).copied().unwrap_or(0);
            let hi = program.get(pc.saturating_add(2)).copied().unwrap_or(0);
            if usize::from(u16::from_le_bytes([lo, hi])) >= state_len {
                return Err(ProgramError::StateIndex(pc));
            }
        }
        depth = depth.checked_sub(pop).ok_or(ProgramError::Underflow(pc))?;
        depth = depth.saturating_add(push);
        if depth > MAX_STACK {
            return Err(ProgramError::Overflow(pc));
        }
        deepest = deepest.max(depth);
        pc = end;
    }
    if depth == 1 {
        Ok(deepest)
    } else {
        Err(ProgramError::Result)
    }
}

/// Calls `f` with the state index of every `LOAD` of `program`, in
/// order (what a program reads; the compiler derives a node's input
/// view from it). Stops at the first byte that is not an opcode.
pub fn for_each_load(program: &[u8], mut f: impl FnMut(u16)) {
    let mut pc = 0usize;
    while let Some(&op) = program.get(pc) {
        let Some((_, _, operand)) = arity(op) else {
            return;
        };
        if op == LOAD {
            let lo = program.get(pc.saturating_add(1)).copied().unwrap_or(0);
            let hi = program.get(pc.saturating_add(2)).copied().unwrap_or(0);
            f(u16::from_le_bytes([lo, hi]));
        }
        pc = pc.saturating_add(1).saturating_add(operand);
    }
}

fn clip1(x: f32) -> f32 {
    if x.is_nan() {
        -1.0
    } else {
        x.clamp(-1.0, 1.0)
    }
}

/// Runs a program that passed [`check`] on `state`. A program that did not
/// pass gives `-1` ("does not hold") instead of panicking.
pub fn run(program: &[u8], state: &[f32]) -> f32 {
    let mut stack = [0f32; MAX_STACK];
    let mut sp = 0usize;
    let mut pc = 0usize;
    macro_rules! pop {
        () => {{
            let Some(i) = sp.checked_sub(1) else {
                return -1.0;
            };
            sp = i;
            stack.get(i).copied().unwrap_or(f32::NAN)
        }};
    }
    macro_rules! push {
        ($v:expr) => {{
            let v = $v;
            let Some(slot) = stack.get_mut(sp) else {
                return -1.0;
            };
            *slot = v;
            sp = sp.saturating_add(1);
        }};
    }
    while let Some(&op) = program.get(pc) {
        let byte = |k: usize| program.get(pc.saturating_add(k)).copied().unwrap_or(0);
        match op {
            CONST => push!(f32::from_le_bytes([byte(1), byte(2), byte(3), byte(4)])),
            LOAD => push!(state
                .get(usize::from(u16::from_le_bytes([byte(1), byte(2)])))
                .copied()
                .unwrap_or(f32::NAN)),
            ADD | SUB | MUL | DIV | MIN | MAX => {
                let b = pop!();
                let a = pop!();
                push!(match op {
                    ADD => a + b,
                    SUB => a - b,
                    MUL => a * b,
                    DIV => a / b,
                    MIN => a.min(b),
                    _ => a.max(b),
                })
            }
            NEG => {
                let a = pop!();
                push!(-a)
            }
            ABS => {
                let a = pop!();
                push!(libm::fabsf(a))
            }
            SQRT => {
                let a = pop!();
                push!(libm::sqrtf(a))
            }
            SPARSE => {
                let a = pop!();
                push!(if a >= 0.0 { 1.0 } else { -1.0 })
            }
            CLIP => {
                let hi = pop!();
                let lo = pop!();
                let x = pop!();
                push!(x.max(lo).min(hi))
            }
            DUP => {
                let a = pop!();
                push!(a);
                push!(a)
            }
            CLIP1 => {
                let a = pop!();
                push!(clip1(a))
            }
            _ => return -1.0,
        }
        pc = pc
            .saturating_add(1)
            .saturating_add(arity(op).map_or(0, |a| a.2));
    }
    if sp == 1 {
        clip1(stack.first().copied().unwrap_or(-1.0))
    } else {
        -1.0
    }
}

//! Aerodynamic coefficients (being written).
#![allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoefficientKind { Cq, Cp }
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyticAero;
impl AnalyticAero { pub const SHIPPED: Self = Self; }
#[derive(Debug, Clone, PartialEq)]
pub struct AeroTable;
#[derive(Debug, thiserror::Error)]
#[error("x")]
pub struct AeroTableError;
#[derive(Debug, Clone, PartialEq)]
pub enum AeroModel { Analytic(AnalyticAero), Table(AeroTable) }
